// SPDX-License-Identifier: Apache-2.0
// Colour management against independent oracles:
//  - the IEC 61966-2-1 sRGB formula and the published ACEScg matrix (closed forms);
//  - `oiiotool --colorconfig <bundled> --colorconvert` (OIIO's CLI on the same config);
//  - `ocioconvert` (OpenColorIO's own CLI, no OIIO involved).
#include <gtest/gtest.h>

#include <cmath>

#include <OpenImageIO/imagebufalgo.h>

#include <dfx/color.h>
#include <dfx/image_io.h>

#include "dfx_test_util.h"

using namespace dfx;
using dfx_test::TempDir;

namespace {

std::unique_ptr<ColorContext>
bundled()
{
    std::string why;
    auto ctx = ColorContext::create(dfx_test::bundled_config(), &why);
    EXPECT_TRUE(ctx) << why;
    return ctx;
}

// IEC 61966-2-1 decode, the closed form the srgb_texture space must implement.
double
srgb_to_linear(double v)
{
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

} // namespace

TEST(Color, BundledConfigHasTheRequiredSpacesAndRoles)
{
    auto ctx = bundled();
    ASSERT_TRUE(ctx);
    EXPECT_EQ(ctx->scene_linear(), "lin_rec709");
    // Aliases OIIO uses when it tags files must resolve (case-insensitive).
    EXPECT_EQ(ctx->resolve("linear"), "lin_rec709");
    EXPECT_EQ(ctx->resolve("Linear"), "lin_rec709");
    EXPECT_EQ(ctx->resolve("sRGB"), "srgb_texture");
    EXPECT_EQ(ctx->resolve("srgb"), "srgb_texture");
    EXPECT_EQ(ctx->resolve("ACEScg"), "acescg");
    EXPECT_EQ(ctx->resolve("ACES2065-1"), "aces2065_1");
    EXPECT_EQ(ctx->resolve("rec709_g22"), "rec709_g22");
    EXPECT_EQ(ctx->resolve("data"), "raw"); // the data role
    for (const char* role :
        { "default", "reference", "color_picking", "texture_paint", "rendering", "scene_linear" })
        EXPECT_FALSE(ctx->resolve(role).empty()) << role;
    EXPECT_TRUE(ctx->is_data("raw"));
    EXPECT_FALSE(ctx->is_data("lin_rec709"));
    EXPECT_EQ(ctx->resolve("no such space"), "");
    EXPECT_EQ(ctx->default_display(), "sRGB");
    EXPECT_EQ(ctx->default_view("sRGB"), "Standard");
}

TEST(Color, OciocheckPassesOnTheBundledConfig)
{
    // Oracle: OpenColorIO's own validator.
    auto r = dfx_test::run_command("ociocheck --iconfig " + dfx_test::bundled_config());
    EXPECT_EQ(r.exit_code, 0) << r.output;
    EXPECT_NE(r.output.find("passed"), std::string::npos) << r.output;
    EXPECT_EQ(r.output.find("ERROR"), std::string::npos) << r.output;
}

TEST(Color, SrgbDecodeMatchesTheIecFormula)
{
    auto ctx = bundled();
    OIIO::ImageBuf ramp = dfx_test::make_ramp(64, 4, 3, 0.0f, 1.0f);
    OIIO::ImageBuf lin;
    std::string why;
    ASSERT_TRUE(ctx->convert(lin, ramp, "sRGB", "scene_linear", &why)) << why;
    double worst = 0;
    for (OIIO::ImageBuf::ConstIterator<float> a(ramp), b(lin); !a.done(); ++a, ++b)
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(double(b[c]) - srgb_to_linear(a[c])));
    // OCIO's ExponentWithLinear is the exact piecewise curve; float evaluation.
    EXPECT_LT(worst, 1e-5);
}

TEST(Color, SrgbRoundTripIsIdentity)
{
    auto ctx = bundled();
    OIIO::ImageBuf ramp = dfx_test::make_ramp(256, 4, 3, 0.0f, 1.0f);
    OIIO::ImageBuf lin, back;
    std::string why;
    ASSERT_TRUE(ctx->convert(lin, ramp, "srgb_texture", "lin_rec709", &why)) << why;
    ASSERT_TRUE(ctx->convert(back, lin, "lin_rec709", "srgb_texture", &why)) << why;
    EXPECT_LT(dfx_test::max_abs_difference(ramp, back), 1e-6);
}

TEST(Color, AcescgMatrixMatchesThePublishedValues)
{
    // Oracle: ACEScg of linear Rec.709 red/green/blue, i.e. the columns of the
    // standard Rec.709 → AP1 (Bradford) matrix: red → (0.6131, 0.0702, 0.0206).
    auto ctx = bundled();
    OIIO::ImageBuf rgb(OIIO::ImageSpec(3, 1, 3, OIIO::TypeFloat));
    const float primaries[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
    for (int x = 0; x < 3; ++x)
        rgb.setpixel(x, 0, primaries[x], 3);
    OIIO::ImageBuf ap1;
    std::string why;
    ASSERT_TRUE(ctx->convert(ap1, rgb, "lin_rec709", "ACEScg", &why)) << why;
    const float expected[3][3] = { { 0.6131f, 0.0702f, 0.0206f }, { 0.3395f, 0.9164f, 0.1096f },
        { 0.0474f, 0.0134f, 0.8698f } };
    for (int x = 0; x < 3; ++x) {
        float px[3];
        ap1.getpixel(x, 0, px, 3);
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(px[c], expected[x][c], 2e-4) << "primary " << x << " channel " << c;
    }
}

// Conversions agree with oiiotool and with ocioconvert on a ramp (1e-5).
class ColorAgainstTools : public ::testing::TestWithParam<std::pair<const char*, const char*>> { };

TEST_P(ColorAgainstTools, AgreeWithin1e5)
{
    const auto [from, to] = GetParam();
    auto ctx = bundled();
    TempDir dir;
    const std::string in = dir.file("ramp.exr");
    OIIO::ImageBuf ramp = dfx_test::make_ramp(128, 8, 3, 0.0f, 1.5f);
    ASSERT_TRUE(ramp.write(in, OIIO::TypeFloat));

    OIIO::ImageBuf ours;
    std::string why;
    ASSERT_TRUE(ctx->convert(ours, ramp, from, to, &why)) << why;

    // oiiotool on the bundled config.
    const std::string by_oiiotool = dir.file("oiiotool.exr");
    auto r = dfx_test::run_command("oiiotool --colorconfig " + dfx_test::bundled_config() + " " + in
        + " --colorconvert " + from + " " + to + " -d float -o " + by_oiiotool);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    OIIO::ImageBuf theirs(by_oiiotool);
    ASSERT_TRUE(theirs.read(0, 0, true, OIIO::TypeFloat));
    EXPECT_LT(dfx_test::max_abs_difference(ours, theirs), 1e-5) << "vs oiiotool";

    // ocioconvert (OCIO's CLI) reads the config from $OCIO.
    const std::string by_ocio = dir.file("ocioconvert.exr");
    r = dfx_test::run_command("OCIO=" + dfx_test::bundled_config() + " ocioconvert " + in + " "
        + from + " " + by_ocio + " " + to);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    OIIO::ImageBuf ocio(by_ocio);
    ASSERT_TRUE(ocio.read(0, 0, true, OIIO::TypeFloat));
    ASSERT_EQ(ocio.spec().width, ours.spec().width);
    // ocioconvert may write fewer/more channels; compare RGB.
    double worst = 0;
    for (OIIO::ImageBuf::ConstIterator<float> a(ours), b(ocio); !a.done(); ++a, ++b)
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, double(std::abs(a[c] - b[c])));
    EXPECT_LT(worst, 1e-5) << "vs ocioconvert";
}

INSTANTIATE_TEST_SUITE_P(Pairs, ColorAgainstTools,
    ::testing::Values(std::make_pair("srgb_texture", "lin_rec709"),
        std::make_pair("lin_rec709", "srgb_texture"), std::make_pair("lin_rec709", "acescg"),
        std::make_pair("acescg", "aces2065_1"), std::make_pair("rec709_g22", "lin_rec709")),
    [](const auto& info) { return std::string(info.param.first) + "_to_" + info.param.second; });

TEST(Color, ExrColourMetadataSurvivesWriteAndRead)
{
    auto ctx = bundled();
    TempDir dir;
    OIIO::ImageBuf ramp = dfx_test::make_ramp(16, 4, 3, 0.0f, 1.0f);
    for (const char* space : { "lin_rec709", "acescg", "aces2065_1" }) {
        const std::string path = dir.file(std::string(space) + ".exr");
        Item item = Item::colour(ramp, space);
        WriteResult w = write_item(item, path, *ctx, {});
        ASSERT_TRUE(w.ok) << w.error;
        // Read back with plain OIIO: the attributes are really in the file.
        OIIO::ImageBuf raw(path);
        ASSERT_TRUE(raw.read());
        const OIIO::ParamValue* chroma = raw.spec().find_attribute("chromaticities");
        ASSERT_TRUE(chroma) << space;
        Chromaticities expected;
        ASSERT_TRUE(ctx->chromaticities(space, expected));
        const float* xy = static_cast<const float*>(chroma->data());
        for (int k = 0; k < 8; ++k)
            EXPECT_FLOAT_EQ(xy[k], expected.xy[k]) << space << " " << k;
        EXPECT_EQ(raw.spec().get_string_attribute("colorInteropID"), ctx->interop_id(space));
        EXPECT_EQ(raw.spec().format, OIIO::TypeFloat) << "EXR output is float by default";
        // And our reader maps it back to the same colour space.
        Item back;
        std::string why;
        ASSERT_TRUE(read_item(path, *ctx, "", back, &why)) << why;
        EXPECT_EQ(back.colorspace, space);
    }
}

TEST(Color, HalfOutputOnRequest)
{
    auto ctx = bundled();
    TempDir dir;
    const std::string path = dir.file("half.exr");
    WriteOptions options;
    options.datatype = "half";
    WriteResult w = write_item(
        Item::colour(dfx_test::make_ramp(8, 2, 3, 0, 1), "lin_rec709"), path, *ctx, options);
    ASSERT_TRUE(w.ok) << w.error;
    OIIO::ImageBuf raw(path);
    ASSERT_TRUE(raw.read());
    EXPECT_EQ(raw.nativespec().format, OIIO::TypeHalf);
}

TEST(Color, PngGoesThroughTheDisplayView)
{
    // Oracle: oiiotool --ociodisplay sRGB Standard on the same config.
    auto ctx = bundled();
    TempDir dir;
    OIIO::ImageBuf ramp = dfx_test::make_ramp(64, 4, 3, 0.0f, 1.0f);
    const std::string in = dir.file("lin.exr"), ours = dir.file("ours.png"),
                      theirs = dir.file("theirs.png");
    ASSERT_TRUE(ramp.write(in, OIIO::TypeFloat));
    WriteResult w = write_item(Item::colour(ramp, "lin_rec709"), ours, *ctx, {});
    ASSERT_TRUE(w.ok) << w.error;
    auto r = dfx_test::run_command("oiiotool --colorconfig " + dfx_test::bundled_config() + " " + in
        + " --ociodisplay:from=lin_rec709 sRGB Standard -d uint8 -o " + theirs);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    OIIO::ImageBuf a(ours), b(theirs);
    ASSERT_TRUE(a.read(0, 0, true, OIIO::TypeFloat) && b.read(0, 0, true, OIIO::TypeFloat));
    EXPECT_EQ(dfx_test::max_abs_difference(a, b), 0.0) << "identical 8-bit codes";
}

TEST(Color, ConfigPrecedence)
{
    // --colorconfig > $OCIO > bundled.
    TempDir dir;
    std::string why;
    const char* saved = std::getenv("OCIO");
    const std::string saved_value = saved ? saved : "";

    unsetenv("OCIO");
    auto b = ColorContext::create("", &why);
    ASSERT_TRUE(b) << why;
    EXPECT_EQ(b->config_origin(), "bundled");

    setenv("OCIO", dfx_test::bundled_config().c_str(), 1);
    auto e = ColorContext::create("", &why);
    ASSERT_TRUE(e) << why;
    EXPECT_EQ(e->config_origin(), "$OCIO");

    auto x = ColorContext::create(dfx_test::bundled_config(), &why);
    ASSERT_TRUE(x) << why;
    EXPECT_EQ(x->config_origin(), "--colorconfig");

    // A missing or broken config is an error naming it.
    EXPECT_FALSE(ColorContext::create(dir.file("missing.ocio"), &why));
    EXPECT_NE(why.find("missing.ocio"), std::string::npos) << why;
    {
        FILE* f = std::fopen(dir.file("broken.ocio").c_str(), "w");
        std::fputs("ocio_profile_version: 2.1\nroles: {\n", f);
        std::fclose(f);
    }
    EXPECT_FALSE(ColorContext::create(dir.file("broken.ocio"), &why));
    EXPECT_NE(why.find("broken.ocio"), std::string::npos) << why;

    if (saved)
        setenv("OCIO", saved_value.c_str(), 1);
    else
        unsetenv("OCIO");
}

TEST(Color, UnknownColourSpaceIsAnError)
{
    auto ctx = bundled();
    TempDir dir;
    const std::string path = dir.file("a.exr");
    ASSERT_TRUE(dfx_test::make_ramp(4, 4, 3, 0, 1).write(path));
    Item item;
    std::string why;
    EXPECT_FALSE(read_item(path, *ctx, "NotASpace", item, &why));
    EXPECT_NE(why.find("NotASpace"), std::string::npos) << why;
    EXPECT_NE(why.find("a.exr"), std::string::npos) << why;
}

// Chromaticities name a linear space by its Bradford-adapted RGB→XYZ(D65)
// matrix (docs/design.md §15). Oracle: the published primaries and whites
// (ITU-R BT.709, SMPTE ST 2065-1 AP0, ACEScg AP1, SMPTE EG 432-1 P3-D65).
TEST(Color, ChromaticitiesIdentifyTheLinearSpace)
{
    auto ctx = bundled();
    const Chromaticities rec709
        = { { 0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f } };
    const Chromaticities ap1
        = { { 0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f } };
    const Chromaticities ap0
        = { { 0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.0770f, 0.32168f, 0.33767f } };
    const Chromaticities p3
        = { { 0.680f, 0.320f, 0.265f, 0.690f, 0.150f, 0.060f, 0.3127f, 0.3290f } };
    const Chromaticities xyz = { { 1, 0, 0, 1, 0, 0, 1.0f / 3, 1.0f / 3 } };
    EXPECT_EQ(ctx->identify(rec709), "lin_rec709");
    EXPECT_EQ(ctx->identify(ap1), "acescg");
    EXPECT_EQ(ctx->identify(ap0), "aces2065_1");
    EXPECT_EQ(ctx->identify(xyz), "cie_xyz_d65");
    double distance = 0;
    EXPECT_EQ(ctx->identify(p3, &distance), "") << "the bundled config has no P3 space";
    EXPECT_GT(distance, 0.05);
    // AP1 primaries with a D65 white are not ACEScg.
    Chromaticities ap1_d65 = ap1;
    ap1_d65.xy[6] = 0.3127f, ap1_d65.xy[7] = 0.3290f;
    EXPECT_EQ(ctx->identify(ap1_d65, &distance), "");
    EXPECT_GT(distance, ColorContext::k_chromaticity_tolerance);
    // The tolerance as stated in color.h: red x + 0.002 is still Rec.709, + 0.003 is not.
    Chromaticities shifted = rec709;
    shifted.xy[0] += 0.002f;
    EXPECT_EQ(ctx->identify(shifted), "lin_rec709");
    shifted.xy[0] += 0.001f;
    EXPECT_EQ(ctx->identify(shifted), "");
    // Non-linear spaces are never the answer (the transfer curve is not in xy).
    EXPECT_FALSE(ctx->is_linear("srgb_texture"));
    EXPECT_TRUE(ctx->is_linear("acescg"));
}

// A studio-style config: spaces without interop ids. No id is invented; the
// primaries come from the matrices (an interchange role as the anchor).
TEST(Color, StudioSpacesWithoutInteropIds)
{
    TempDir dir;
    const std::string path = dir.file("studio.ocio");
    {
        FILE* f = std::fopen(path.c_str(), "w");
        std::fputs(
            "ocio_profile_version: 2.1\nsearch_path: \"\"\nstrictparsing: true\n"
            "roles: {default: Linear, reference: Linear, scene_linear: Linear, data: Raw,\n"
            "  cie_xyz_d65_interchange: XYZ}\n"
            "file_rules:\n  - !<Rule> {name: Default, colorspace: default}\n"
            "displays:\n  sRGB:\n    - !<View> {name: Raw, colorspace: Raw}\n"
            "colorspaces:\n"
            "  - !<ColorSpace> {name: Linear, encoding: scene-linear}\n"
            "  - !<ColorSpace>\n    name: ACEScg\n    to_scene_reference: !<MatrixTransform> "
            "{matrix: [1.70505099, -0.62179212, -0.08325887, 0, -0.13025642, 1.14080474, "
            "-0.01054832, 0, -0.02400336, -0.12896898, 1.15297233, 0, 0, 0, 0, 1]}\n"
            "  - !<ColorSpace>\n    name: XYZ\n    to_scene_reference: !<MatrixTransform> "
            "{matrix: [3.2409699, -1.5373832, -0.4986108, 0, -0.9692436, 1.8759675, "
            "0.0415551, 0, 0.0556301, -0.2039770, 1.0569715, 0, 0, 0, 0, 1]}\n"
            "  - !<ColorSpace> {name: Raw, isdata: true}\n",
            f);
        std::fclose(f);
    }
    std::string why;
    auto ctx = ColorContext::create(path, &why);
    ASSERT_TRUE(ctx) << why;
    EXPECT_EQ(ctx->interop_id("Linear"), "");
    EXPECT_EQ(ctx->interop_id("ACEScg"), "");
    EXPECT_EQ(ctx->interop_id("Raw"), "data");
    Chromaticities linear;
    ASSERT_TRUE(ctx->chromaticities("Linear", linear));
    const float rec709[8] = { 0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f };
    for (int k = 0; k < 8; ++k)
        EXPECT_NEAR(linear.xy[k], rec709[k], 2e-5) << k; // the sRGB matrix's 7 digits
    const Chromaticities ap1
        = { { 0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f } };
    EXPECT_EQ(ctx->identify(ap1), "ACEScg");
    EXPECT_EQ(ctx->interop_to_config("lin_ap1_scene"), "ACEScg");
    Chromaticities acescg;
    ASSERT_TRUE(ctx->chromaticities("ACEScg", acescg));
    EXPECT_EQ(ctx->identify(acescg), "ACEScg") << "written primaries read back as the same space";
    // Tagging: no colorInteropID for a space without one.
    OIIO::ImageSpec spec(4, 4, 3, OIIO::TypeFloat);
    spec.attribute("colorInteropID", "stale");
    tag_colorspace(spec, Item::colour(OIIO::ImageBuf(spec), "Linear"), *ctx);
    EXPECT_EQ(spec.find_attribute("colorInteropID"), nullptr);
    EXPECT_EQ(spec.get_string_attribute("dfx:ColorSpace"), "Linear");
}
