// SPDX-License-Identifier: Apache-2.0
// The declaration-driven parameter checks and the host's command grammar
// (modifiers with quoting, frame ranges and patterns), against hand-worked cases.
#include <gtest/gtest.h>

#include <dfx/operator.h>

#include "dfxtool.h"

using namespace dfx;

namespace {
OpDecl
sample_decl()
{
    OpDecl d;
    d.name = "Sample";
    d.verb = "sample";
    d.params = { { "n", ParamType::Int, "4", "levels", 1, 64 },
                 { "gain", ParamType::Float, "0.5", "gain", 0, 2 },
                 { "flag", ParamType::Bool, "0", "a flag" },
                 { "mode", ParamType::Enum, "fast", "mode", -INFINITY, INFINITY, { "fast", "good" } },
                 { "color", ParamType::FloatList, "1,1,1", "rgb", 0, 10, {}, 3 },
                 { "file", ParamType::String, "", "a file" } };
    return d;
}
}  // namespace

TEST(Params, DefaultsComeFromTheDeclaration)
{
    const OpDecl d = sample_decl();
    Params p(&d);
    EXPECT_EQ(p.get_int("n"), 4);
    EXPECT_FLOAT_EQ(p.get_float("gain"), 0.5f);
    EXPECT_FALSE(p.get_bool("flag"));
    EXPECT_EQ(p.get_string("mode"), "fast");
    EXPECT_EQ(p.get_floats("color"), (std::vector<float> { 1, 1, 1 }));
    EXPECT_FALSE(p.has("n"));
}

TEST(Params, ValuesAreTypeAndRangeChecked)
{
    const OpDecl d = sample_decl();
    Params p(&d);
    std::string why;
    EXPECT_TRUE(p.set("n", "8", &why));
    EXPECT_EQ(p.get_int("n"), 8);
    EXPECT_TRUE(p.has("n"));
    EXPECT_FALSE(p.set("n", "2.5", &why));
    EXPECT_NE(why.find("integer"), std::string::npos);
    EXPECT_FALSE(p.set("n", "65", &why));
    EXPECT_NE(why.find("outside"), std::string::npos);
    EXPECT_FALSE(p.set("gain", "nan", &why));
    EXPECT_FALSE(p.set("gain", "abc", &why));
    EXPECT_TRUE(p.set("flag", "true", &why));
    EXPECT_TRUE(p.get_bool("flag"));
    EXPECT_FALSE(p.set("mode", "slow", &why));
    EXPECT_NE(why.find("fast, good"), std::string::npos);
    EXPECT_FALSE(p.set("color", "1,2", &why));
    EXPECT_TRUE(p.set("color", "0.1, 0.2 ,0.3", &why));
    EXPECT_EQ(p.get_floats("color"), (std::vector<float> { 0.1f, 0.2f, 0.3f }));
    EXPECT_FALSE(p.set("nosuch", "1", &why));
    EXPECT_NE(why.find("unknown modifier"), std::string::npos);
}

TEST(Grammar, ModifiersWithQuotes)
{
    auto a = tool::parse_arg("--heightfield:n=4:file='a:b.exr':flag");
    EXPECT_TRUE(a.is_option);
    EXPECT_EQ(a.command, "heightfield");
    ASSERT_EQ(a.modifiers.size(), 3u);
    EXPECT_EQ(a.modifiers[0], std::make_pair(std::string("n"), std::string("4")));
    EXPECT_EQ(a.modifiers[1], std::make_pair(std::string("file"), std::string("a:b.exr")));
    EXPECT_EQ(a.modifiers[2], std::make_pair(std::string("flag"), std::string("1")));
    auto b = tool::parse_arg("-o:datatype=half");
    EXPECT_EQ(b.command, "o");
    auto c = tool::parse_arg("photo.exr");
    EXPECT_FALSE(c.is_option);
    auto d = tool::parse_arg("-0.5");
    EXPECT_FALSE(d.is_option) << "negative numbers are values";
    auto e = tool::parse_arg("--x:v=\"he said: hi\"");
    EXPECT_EQ(e.modifiers[0].second, "he said: hi");
}

TEST(Grammar, FrameRanges)
{
    std::vector<int> f;
    std::string why;
    ASSERT_TRUE(tool::parse_frame_range("1-3", f, &why));
    EXPECT_EQ(f, (std::vector<int> { 1, 2, 3 }));
    ASSERT_TRUE(tool::parse_frame_range("1-7x3", f, &why));
    EXPECT_EQ(f, (std::vector<int> { 1, 4, 7 }));
    ASSERT_TRUE(tool::parse_frame_range("5-3", f, &why));
    EXPECT_EQ(f, (std::vector<int> { 5, 4, 3 }));
    ASSERT_TRUE(tool::parse_frame_range("1,3,10-11", f, &why));
    EXPECT_EQ(f, (std::vector<int> { 1, 3, 10, 11 }));
    EXPECT_FALSE(tool::parse_frame_range("a-b", f, &why));
}

TEST(Grammar, FramePatterns)
{
    EXPECT_EQ(tool::substitute_frame("img.#.exr", 7), "img.0007.exr");
    EXPECT_EQ(tool::substitute_frame("img.%04d.exr", 7), "img.0007.exr");
    EXPECT_EQ(tool::substitute_frame("img.%d.exr", 12), "img.12.exr");
    EXPECT_EQ(tool::substitute_frame("img.@@.exr", 3), "img.03.exr");
    EXPECT_EQ(tool::substitute_frame("img.#@@.exr", 3), "img.000003.exr");
    bool changed = true;
    EXPECT_EQ(tool::substitute_frame("plain.exr", 3, &changed), "plain.exr");
    EXPECT_FALSE(changed);
    EXPECT_EQ(tool::substitute_frame("50%.exr", 3), "50%.exr");
}
