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
} // namespace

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

// ---------------------------------------------------------------------------
// ParamTable: parameters declared once, bound to a Settings struct
// ---------------------------------------------------------------------------

#include <dfx/param_table.h>
#include <dfx/result.h>

namespace {

enum class Mode { Fast, Good };
struct Inner {
    double depth = 0.25;
};
struct SampleSettings {
    int n = 4;
    float gain = 0.45f;
    double tolerance = 1e-6;
    bool flag = false;
    Mode mode = Mode::Fast;
    Imath::V3f color { 1.0f, 0.5f, 0.25f };
    std::optional<Imath::V2d> point;
    std::optional<double> pitch;
    std::string file;
    size_t budget = 20000;
    Inner inner;
};

const ParamTable<SampleSettings>&
sample_params()
{
    using S = SampleSettings;
    static const auto table
        = ParamTable<S>()
              .add("n", &S::n, "levels", 1, 64)
              .add("gain", &S::gain, "gain", 0, 2)
              .add("tolerance", &S::tolerance, "stop below", 0, 1)
              .add("flag", &S::flag, "a flag")
              .add("mode", &S::mode,
                  { { "fast", Mode::Fast }, { "good", Mode::Good }, { "quick", Mode::Fast } },
                  "mode")
              .add("color", &S::color, "rgb", 0, 10)
              .add("point", &S::point, "x,y")
              .add("pitch", &S::pitch, "degrees", -90, 90)
              .add("file", &S::file, "a file")
              .add("budget", &S::budget, "count", 0, 1e8)
              .add("depth", &S::inner, &Inner::depth, "metres", 0, 10);
    return table;
}

OpDecl
table_decl()
{
    OpDecl d;
    d.name = "TableSample";
    d.verb = "tablesample";
    d.params = sample_params().declarations();
    return d;
}

} // namespace

// Oracle: the struct's own initialisers, printed the way they were written.
TEST(ParamTable, DeclarationTypesAndDefaultsComeFromTheStruct)
{
    const OpDecl d = table_decl();
    ASSERT_EQ(d.params.size(), 11u);
    auto p = [&](const char* name) { return d.find_param(name); };
    EXPECT_EQ(p("n")->type, ParamType::Int);
    EXPECT_EQ(p("n")->default_value, "4");
    EXPECT_EQ(p("n")->max_value, 64);
    EXPECT_EQ(p("gain")->type, ParamType::Float);
    EXPECT_EQ(p("gain")->default_value, "0.45");
    EXPECT_EQ(p("tolerance")->default_value, "1e-6");
    EXPECT_EQ(p("flag")->type, ParamType::Bool);
    EXPECT_EQ(p("flag")->default_value, "0");
    EXPECT_EQ(p("mode")->type, ParamType::Enum);
    EXPECT_EQ(p("mode")->default_value, "fast");
    EXPECT_EQ(p("mode")->choices, (std::vector<std::string> { "fast", "good", "quick" }));
    EXPECT_EQ(p("color")->type, ParamType::FloatList);
    EXPECT_EQ(p("color")->list_size, 3);
    EXPECT_EQ(p("color")->default_value, "1,0.5,0.25");
    EXPECT_EQ(p("point")->list_size, 2);
    EXPECT_EQ(p("point")->default_value, "");
    EXPECT_EQ(p("pitch")->default_value, "");
    EXPECT_EQ(p("file")->type, ParamType::String);
    EXPECT_EQ(p("budget")->type, ParamType::Int);
    EXPECT_EQ(p("budget")->default_value, "20000");
    EXPECT_EQ(p("depth")->default_value, "0.25");
}

// Oracle: what the user typed, read as the old getters read it (floats in
// single precision), and Settings{} for everything else.
TEST(ParamTable, ParseFillsTheSettings)
{
    const OpDecl d = table_decl();
    Params given(&d);
    std::string why;
    ASSERT_TRUE(given.set("n", "8", &why)) << why;
    ASSERT_TRUE(given.set("tolerance", "0.1", &why)) << why;
    ASSERT_TRUE(given.set("mode", "good", &why)) << why;
    ASSERT_TRUE(given.set("point", "3.5,-2", &why)) << why;
    ASSERT_TRUE(given.set("depth", "2", &why)) << why;
    ASSERT_TRUE(given.set("flag", "on", &why)) << why;
    SampleSettings s;
    s.gain = -7; // parse() starts from Settings{}
    ASSERT_TRUE(sample_params().parse(given, s, &why)) << why;
    EXPECT_EQ(s.n, 8);
    EXPECT_EQ(s.gain, 0.45f);
    EXPECT_EQ(s.tolerance, double(0.1f)) << "Float parameters are single precision";
    EXPECT_TRUE(s.flag);
    EXPECT_EQ(s.mode, Mode::Good);
    ASSERT_TRUE(s.point.has_value());
    EXPECT_EQ(*s.point, Imath::V2d(3.5, -2));
    EXPECT_FALSE(s.pitch.has_value()) << "an optional not given stays unset";
    EXPECT_EQ(s.inner.depth, 2.0);
    EXPECT_EQ(s.budget, 20000u);
    EXPECT_EQ(s.color, Imath::V3f(1.0f, 0.5f, 0.25f));
    // No modifiers at all: exactly the struct's defaults (shortest text reads back).
    SampleSettings defaults;
    ASSERT_TRUE(sample_params().parse(Params(&d), defaults, &why));
    EXPECT_EQ(defaults.gain, SampleSettings().gain);
    EXPECT_EQ(defaults.tolerance, double(1e-6f));
    // Another name for the same enum value reads as that value.
    Params quick(&d);
    ASSERT_TRUE(quick.set("mode", "quick", &why));
    ASSERT_TRUE(sample_params().parse(quick, s, &why));
    EXPECT_EQ(s.mode, Mode::Fast);
}

// A misspelt name in an operator's code is an error, not a silent 0: the
// getters record it and the host fails the command (dfxtool.cpp).
TEST(Params, ReadingAnUndeclaredNameIsRecorded)
{
    const OpDecl d = sample_decl();
    Params p(&d);
    EXPECT_EQ(p.get_float("gian"), 0.0f);
    EXPECT_EQ(p.get_int("n"), 4);
    EXPECT_EQ(p.get_string("flie"), "");
    EXPECT_EQ(p.undeclared_reads(), (std::vector<std::string> { "gian", "flie" }));
}

// Result: errors like ImageBuf's (several kept, cleared by geterror), warnings
// and infos kept apart.
TEST(Result, ErrorsWarningsAndInfos)
{
    MeshResult r;
    EXPECT_FALSE(r.has_error());
    r.errorfmt("first {}", 1);
    r.error("second");
    r.warnfmt("careful: {}", "x");
    r.info("figure");
    EXPECT_TRUE(r.has_error());
    EXPECT_EQ(r.geterror(false), "first 1\nsecond");
    EXPECT_EQ(r.geterror(), "first 1\nsecond");
    EXPECT_FALSE(r.has_error());
    EXPECT_EQ(r.warnings(), (std::vector<std::string> { "careful: x" }));
    EXPECT_EQ(r.infos(), (std::vector<std::string> { "figure" }));
    OpContext ctx;
    r.error("bad");
    EXPECT_FALSE(forward_result(r, ctx, "input 'a': "));
    EXPECT_EQ(ctx.error, "input 'a': bad");
    EXPECT_EQ(ctx.warnings.size(), 1u);
}
