// SPDX-License-Identifier: Apache-2.0
// Plugin loading: good plugins load, bad files give one warning each naming the
// file and the reason, and loading carries on.
#include <gtest/gtest.h>

#include <dfx/registry.h>

using namespace dfx;

namespace {
bool
any_contains(const std::vector<std::string>& lines, const std::string& a, const std::string& b)
{
    for (const auto& l : lines)
        if (l.find(a) != std::string::npos && l.find(b) != std::string::npos)
            return true;
    return false;
}
} // namespace

TEST(Registry, LoadsGoodPluginsAndWarnsAboutBadOnes)
{
    Registry registry;
    const int added = registry.load_plugins(DFX_TEST_BAD_PLUGIN_DIR);
    EXPECT_EQ(added, 1); // only good_plugin.so
    const Operator* op = registry.find_by_verb("testecho");
    ASSERT_TRUE(op);
    EXPECT_EQ(op->decl().name, "TestEcho");
    EXPECT_NE(registry.origin(op).find("dfx_test_good.so"), std::string::npos);

    const auto warnings = registry.take_warnings();
    EXPECT_EQ(warnings.size(), 3u) << "one warning per bad file";
    EXPECT_TRUE(any_contains(warnings, "text_file.so", "not loaded"));
    EXPECT_TRUE(any_contains(warnings, "dfx_test_no_entry.so", "not a DropletFX plugin"));
    EXPECT_TRUE(any_contains(warnings, "dfx_test_wrong_abi.so", "ABI version"));
    EXPECT_TRUE(registry.take_warnings().empty()) << "warnings are taken once";
}

TEST(Registry, FindsTheRealPluginsOnTheDefaultPath)
{
    // ctest sets DFX_PLUGIN_PATH to the build's plugin folder.
    Registry registry;
    registry.load_plugins(Registry::default_search_path());
    const Operator* op = registry.find_by_name("DifferentialComposite");
    ASSERT_TRUE(op);
    EXPECT_EQ(op->decl().verb, "diffcomp");
    EXPECT_NE(registry.origin(op).find("dfx_diffcomp.so"), std::string::npos);
    EXPECT_EQ(registry.find_by_verb("diffcomp"), op);
}

TEST(Registry, DuplicateNamesAreRefused)
{
    Registry a;
    a.load_plugins(DFX_TEST_BAD_PLUGIN_DIR);
    const Operator* op = a.find_by_verb("testecho");
    ASSERT_TRUE(op);
    EXPECT_FALSE(a.add(op, "/elsewhere/other.so"));
    const auto warnings = a.take_warnings();
    EXPECT_TRUE(any_contains(warnings, "other.so", "already provided"));
}

namespace {
class TwiceOp final : public Operator {
public:
    const OpDecl& decl() const override
    {
        static const OpDecl d = [] {
            OpDecl d;
            d.name = "Twice";
            d.verb = "twice";
            d.params = { { "gain", ParamType::Float, "1", "one" },
                { "gain", ParamType::Float, "2", "the same name again" } };
            return d;
        }();
        return d;
    }
    bool run(OpContext&, const std::vector<Item>&, const Params&, std::vector<Item>&) const override
    {
        return true;
    }
};
} // namespace

TEST(Registry, AParameterDeclaredTwiceIsRefused)
{
    static const TwiceOp op;
    Registry r;
    EXPECT_FALSE(r.add(&op, "test"));
    EXPECT_TRUE(any_contains(r.take_warnings(), "Twice", "'gain' twice"));
    EXPECT_EQ(r.find_by_verb("twice"), nullptr);
}

TEST(Registry, EditDistance)
{
    EXPECT_EQ(edit_distance("diffcomp", "diffcomp"), 0);
    EXPECT_EQ(edit_distance("difcomp", "diffcomp"), 1);
    EXPECT_EQ(edit_distance("kitten", "sitting"), 3);
    EXPECT_EQ(edit_distance("", "abc"), 3);
}
