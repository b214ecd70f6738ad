// SPDX-License-Identifier: Apache-2.0
// GlassTemplate: the three regions behave as issue 6 specifies, determinism,
// identity, bad input. Each test names its oracle.
#include <cmath>
#include <cstring>
#include <memory>

#include <gtest/gtest.h>

#include <OpenImageIO/imagebufalgo.h>

#include <dfx/operator.h>

#include "dfx_test_util.h"
#include "glass_template.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {

constexpr int W = 120, H = 80;

/// A template of vertical bands: value `v[k]` in band k of `n` equal bands.
ImageBuf
band_template(std::initializer_list<float> values, int w = W, int h = H)
{
    const std::vector<float> v(values);
    ImageBuf t(ImageSpec(w, h, 1, OIIO::TypeFloat));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float value = v[size_t(x) * v.size() / w];
            t.setpixel(x, y, &value, 1);
        }
    return t;
}

ImageBuf
uniform_template(float value, int w = W, int h = H)
{
    return band_template({ value }, w, h);
}

/// Settings scaled for tiny images: small droplets, modest blur.
dfx::GlassTemplateSettings
small_settings()
{
    dfx::GlassTemplateSettings s;
    s.radius = Imath::V2f(2.0f, 5.0f);
    s.density = 0.4f;
    s.fog_blur = 9.0f;
    s.gloss_window = 5.0f;
    s.samples = 2;
    return s;
}

struct GlassRun {
    ImageBuf final_image, passes;
    dfx::GlassTemplateReport report;
    std::vector<std::string> warnings;
    std::string error;
    bool ok = false;
};

GlassRun
run(const ImageBuf& templ, const ImageBuf& background, const dfx::GlassTemplateSettings& s,
    int nthreads = 0)
{
    GlassRun r;
    dfx::GlassTemplateResult result;
    r.ok = dfx::glass_template(result, templ, background, s, {}, nthreads);
    r.final_image = std::move(result.final_image);
    r.passes = std::move(result.passes);
    r.report = result.report;
    r.warnings = result.warnings();
    r.error = result.geterror();
    return r;
}

float
pass(const ImageBuf& passes, int x, int y, int channel)
{
    float v[5];
    passes.getpixel(x, y, v, 5);
    return v[channel];
}
enum { k_a = 0, k_gloss = 1, k_dots = 2, k_height = 3, k_region = 4 };

bool
same_bits(const ImageBuf& a, const ImageBuf& b)
{
    return a.spec().image_bytes() == b.spec().image_bytes()
        && std::memcmp(a.localpixels(), b.localpixels(), a.spec().image_bytes()) == 0;
}

bool
contains(const std::vector<std::string>& messages, const std::string& word)
{
    for (const auto& m : messages)
        if (m.find(word) != std::string::npos)
            return true;
    return false;
}

} // namespace

// Oracle: the definition "white = clear glass": every white pixel that no
// droplet sample reached (droplet.A = 0) is the background, bit for bit; and
// white pixels farther from any grey pixel than the renderer's parallax bound
// (max_h·|p − c|/f + 1 px, pane_render.h) are never reached.
TEST(GlassTemplate, WhiteRegionIsTheBackgroundBitForBit)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 7, 0.05f, 0.9f);
    const ImageBuf templ = band_template({ 0.0f, 0.5f, 1.0f }); // black | grey | white
    const GlassRun r = run(templ, background, small_settings());
    ASSERT_TRUE(r.ok) << r.error;
    ASSERT_GT(r.report.droplets_placed, 5u);
    int white = 0, exact = 0, far_white = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (pass(r.passes, x, y, k_region) != 0.0f)
                continue;
            ++white;
            float f[3], b[3];
            r.final_image.getpixel(x, y, f, 3);
            background.getpixel(x, y, b, 3);
            if (pass(r.passes, x, y, k_a) == 0.0f) {
                EXPECT_EQ(0, std::memcmp(f, b, sizeof f)) << "white pixel " << x << "," << y;
                ++exact;
            }
            // Grey band ends at x = 80; max height ≤ aspect·r_max = 2.5 px,
            // parallax ≤ 2.5·|p − c|/f < 1 px here, + 1 px rim.
            if (x >= 80 + 3) {
                EXPECT_EQ(pass(r.passes, x, y, k_a), 0.0f) << x << "," << y;
                ++far_white;
            }
        }
    EXPECT_EQ(white, 40 * H);
    EXPECT_GT(exact, 35 * H);
    EXPECT_GT(far_white, 30 * H);
}

// Oracle: oiiotool (an independent program) blurring the background with the
// stated width, `oiiotool bg.exr --blur 9x9`: where the gloss map is 1, the
// fog with veil 0 is exactly that blur. Tolerance 2e-6: our blur is the
// separable form of the same normalised Gaussian (float rounding of two 1-D
// sums vs one 2-D sum, values ≤ 1).
TEST(GlassTemplate, BlackRegionIsBlurredByTheStatedWidth)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 11, 0.0f, 1.0f);
    dfx_test::TempDir dir;
    ASSERT_TRUE(background.write(dir.file("bg.exr"), OIIO::TypeFloat));
    const auto tool = dfx_test::run_command(
        "oiiotool " + dir.file("bg.exr") + " --blur 9x9 -d float -o " + dir.file("ref.exr"));
    ASSERT_EQ(tool.exit_code, 0) << tool.output;
    ImageBuf reference(dir.file("ref.exr"));
    ASSERT_TRUE(reference.read(0, 0, true, OIIO::TypeFloat));

    dfx::GlassTemplateSettings s = small_settings();
    s.fog_veil = 0.0f;
    const GlassRun r = run(uniform_template(0.0f), background, s);
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_TRUE(contains(r.warnings, "entirely black")); // stated warning
    EXPECT_EQ(r.report.droplets_placed, 0u);
    int saturated = 0;
    double worst = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            EXPECT_EQ(pass(r.passes, x, y, k_region), 2.0f);
            if (pass(r.passes, x, y, k_gloss) != 1.0f)
                continue;
            ++saturated;
            float f[3], ref[3];
            r.final_image.getpixel(x, y, f, 3);
            reference.getpixel(x, y, ref, 3);
            for (int c = 0; c < 3; ++c)
                worst = std::max(worst, double(std::abs(f[c] - ref[c])));
        }
    EXPECT_GT(saturated, W * H * 8 / 10); // the comparison covers most of the frame
    EXPECT_LE(worst, 2e-6);

    // With a veil v the fog is (1 − v·G)·blur + v·G·fog_color (closed form).
    s.fog_veil = 0.25f;
    const GlassRun veiled = run(uniform_template(0.0f), background, s);
    ASSERT_TRUE(veiled.ok) << veiled.error;
    for (int y = 0; y < H; y += 7)
        for (int x = 0; x < W; x += 5) {
            if (pass(veiled.passes, x, y, k_gloss) != 1.0f)
                continue;
            float f[3], ref[3];
            veiled.final_image.getpixel(x, y, f, 3);
            reference.getpixel(x, y, ref, 3);
            for (int c = 0; c < 3; ++c)
                EXPECT_NEAR(f[c], 0.75f * ref[c] + 0.25f * s.fog_color[c], 3e-6);
        }
}

// Oracle: the Hadamard product T_g ⊙ P_g (paper §7) — the height field is
// exactly 0 off the grey sub-template; droplet coverage appears only within
// the parallax bound of grey pixels; and the grey band is covered by droplets
// near the asked density (Poisson-disc dart throwing reaches it below the
// ~0.55 jamming limit; clipping at the band edges loses a little: ≥ 60 %).
TEST(GlassTemplate, GreyDropletsOnlyInsideTheGreyRegion)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 3, 0.1f, 0.8f);
    const ImageBuf templ
        = band_template({ 1.0f, 0.5f, 0.0f, 0.5f, 1.0f }); // grey bands at x 24-47, 72-95
    const GlassRun r = run(templ, background, small_settings());
    ASSERT_TRUE(r.ok) << r.error;
    int grey = 0, wet = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float region = pass(r.passes, x, y, k_region);
            const float h = pass(r.passes, x, y, k_height);
            if (region == 1.0f) {
                ++grey;
                wet += h > 0.0f;
            } else {
                EXPECT_EQ(h, 0.0f) << "height off grey at " << x << "," << y;
            }
            const bool near_grey = (x >= 24 - 2 && x < 48 + 2) || (x >= 72 - 2 && x < 96 + 2);
            if (!near_grey) {
                EXPECT_EQ(pass(r.passes, x, y, k_a), 0.0f)
                    << "droplet coverage at " << x << "," << y;
            }
        }
    ASSERT_EQ(grey, 48 * H);
    EXPECT_GT(double(wet) / grey, 0.6 * 0.4);
    EXPECT_LT(double(wet) / grey, 0.4 * 1.05);
}

// Oracle: docs/design.md §1 determinism — counter-based hashing, so the same seed
// gives the same bits with 1 or 2 threads, and another seed another pattern.
TEST(GlassTemplate, SameSeedSameImageAnyThreadCount)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 5);
    const ImageBuf templ = band_template({ 0.0f, 0.5f, 1.0f, 0.5f });
    dfx::GlassTemplateSettings s = small_settings();
    const GlassRun a = run(templ, background, s, 1);
    const GlassRun b = run(templ, background, s, 2);
    ASSERT_TRUE(a.ok && b.ok);
    EXPECT_TRUE(same_bits(a.final_image, b.final_image));
    EXPECT_TRUE(same_bits(a.passes, b.passes));
    s.seed = 2;
    const GlassRun c = run(templ, background, s, 2);
    ASSERT_TRUE(c.ok);
    EXPECT_FALSE(same_bits(a.final_image, c.final_image));
    EXPECT_FALSE(same_bits(a.passes, c.passes));
}

// Oracle: identity — an all-white template changes nothing: the C++ form
// returns the background bit for bit, the operator pushes the very same item.
TEST(GlassTemplate, AllWhiteTemplateReturnsTheBackground)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 9);
    const GlassRun r = run(uniform_template(1.0f), background, small_settings());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_TRUE(r.report.identity);
    EXPECT_TRUE(same_bits(r.final_image, background));

    dfx::GlassTemplateOp op;
    dfx::Params params(&op.decl());
    dfx::OpContext ctx;
    std::vector<dfx::Item> inputs = { dfx::Item::data(uniform_template(1.0f), "white.png"),
        dfx::Item::colour(background, "lin_rec709", "bg.exr") };
    std::vector<dfx::Item> outputs;
    ASSERT_TRUE(op.run(ctx, inputs, params, outputs)) << ctx.error;
    ASSERT_EQ(outputs.size(), 2u);
    EXPECT_EQ(outputs[0].image.get(), inputs[1].image.get());
    EXPECT_TRUE(contains(ctx.warnings, "unchanged"));
}

// Oracle: the defaults live in one place, GlassTemplateSettings{}; the
// declaration prints them and parsing no modifiers gives them back, field by
// field (the table's round trip; a float printed shortest reads back exactly).
TEST(GlassTemplate, DeclaredDefaultsAreTheStructDefaults)
{
    static const dfx::GlassTemplateOp op;
    dfx::GlassTemplateSettings d;
    d.black_below = -1; // overwritten by parse()
    ASSERT_TRUE(dfx::glass_template_params().parse(dfx::Params(&op.decl()), d));
    const dfx::GlassTemplateSettings s;
    EXPECT_EQ(d.black_below, s.black_below);
    EXPECT_EQ(d.white_above, s.white_above);
    EXPECT_EQ(d.density, s.density);
    EXPECT_EQ(d.radius, s.radius);
    EXPECT_EQ(d.max_droplets, s.max_droplets);
    EXPECT_EQ(d.exponent, s.exponent);
    EXPECT_EQ(d.fog_color, s.fog_color);
    EXPECT_EQ(d.key_color, s.key_color);
    EXPECT_EQ(d.room, s.room);
    EXPECT_EQ(d.samples, s.samples);
    EXPECT_EQ(d.seed, s.seed);
    // Double members travel as floats (ParamTable: Float parameters are single precision).
    EXPECT_EQ(d.ior, double(1.333f));
    EXPECT_EQ(d.key_dir.x, double(-0.45f));
    EXPECT_EQ(d.key_dir.y, double(0.55f));
    EXPECT_EQ(d.key_dir.z, 1.0);
    const dfx::ParamDesc* ior = op.decl().find_param("ior");
    ASSERT_NE(ior, nullptr);
    EXPECT_EQ(ior->default_value, "1.333");
    EXPECT_EQ(op.decl().find_param("radius")->default_value, "2,14");
}

// Oracle: a constant panorama of radiance L is, by definition, the uniform
// room L: the two renders agree to float rounding of the bilinear weights.
TEST(GlassTemplate, ConstantPanoramaEqualsTheUniformRoom)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 4, 0.1f, 0.7f);
    const ImageBuf templ = band_template({ 0.5f });
    dfx::GlassTemplateSettings s = small_settings();
    s.room = Imath::V3f(0.3f, 0.2f, 0.1f);
    const GlassRun uniform = run(templ, background, s);
    ImageBuf env(ImageSpec(32, 16, 3, OIIO::TypeFloat));
    const float colour[3] = { 0.3f, 0.2f, 0.1f };
    OIIO::ImageBufAlgo::fill(env, colour);
    s.environment = &env;
    s.env_yaw = 33;
    const GlassRun panorama = run(templ, background, s);
    ASSERT_TRUE(uniform.ok && panorama.ok);
    ASSERT_GT(uniform.report.droplets_placed, 10u);
    EXPECT_LE(dfx_test::max_abs_difference(uniform.final_image, panorama.final_image), 1e-6);
    // ...and a brighter panorama brightens the droplets (reflections are seen).
    const float bright[3] = { 3.0f, 2.0f, 1.0f };
    OIIO::ImageBufAlgo::fill(env, bright);
    const GlassRun brighter = run(templ, background, s);
    EXPECT_GT(OIIO::ImageBufAlgo::computePixelStats(brighter.final_image).avg[0],
        OIIO::ImageBufAlgo::computePixelStats(uniform.final_image).avg[0] + 1e-3);
}

// Oracle: morphological opening (by definition it keeps every region at least
// as wide as the square): a 2-px antialiased rim between black and white is
// not a grey region; a 24-px grey band is kept whole.
TEST(GlassTemplate, AntialiasedEdgesGrowNoDroplets)
{
    ImageBuf templ(ImageSpec(W, H, 1, OIIO::TypeFloat));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            // black | 2-px ramp (0.33, 0.66) | white | grey band x 90..113 | white
            float v = x < 40 ? 0.0f : x < 42 ? (x - 39) / 3.0f : (x >= 90 && x < 114) ? 0.5f : 1.0f;
            templ.setpixel(x, y, &v, 1);
        }
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 2);
    const GlassRun r = run(templ, background, small_settings());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_EQ(r.report.thin_grey_removed, size_t(2 * H));
    EXPECT_EQ(r.report.grey_pixels, size_t(24 * H));
    EXPECT_TRUE(contains(r.warnings, "grey_min_width"));
    for (int y = 0; y < H; ++y) {
        EXPECT_EQ(pass(r.passes, 40, y, k_region), 2.0f); // 0.33 < 0.5: black
        EXPECT_EQ(pass(r.passes, 41, y, k_region), 0.0f); // 0.66: white
        for (int x = 36; x < 46; ++x)
            EXPECT_EQ(pass(r.passes, x, y, k_height), 0.0f);
    }
}

// Oracle: the shading formula is a sum over lights: a fill light brightens
// only pixels droplets cover (elsewhere bit-identical), never darkens one.
TEST(GlassTemplate, FillLightAddsOnlyToDroplets)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 8, 0.1f, 0.6f);
    const ImageBuf templ = band_template({ 0.5f, 1.0f });
    dfx::GlassTemplateSettings s = small_settings();
    const GlassRun dark = run(templ, background, s);
    s.fill_color = Imath::V3f(2.0f);
    s.fill_dir = Imath::V3d(0, 0, 1); // straight behind the camera
    s.fill_size = 40;
    const GlassRun lit = run(templ, background, s);
    ASSERT_TRUE(dark.ok && lit.ok);
    int brighter = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float a[3], b[3];
            dark.final_image.getpixel(x, y, a, 3);
            lit.final_image.getpixel(x, y, b, 3);
            if (pass(dark.passes, x, y, k_a) == 0.0f) {
                EXPECT_EQ(0, std::memcmp(a, b, sizeof a)) << x << "," << y;
                continue;
            }
            for (int c = 0; c < 3; ++c)
                EXPECT_GE(b[c], a[c]);
            brighter += b[0] > a[0] + 1e-4f;
        }
    EXPECT_GT(brighter, 50);
}

// Oracle: the progress contract (operator.h): fractions in [0, 1], never
// decreasing, ending at 1, several updates over a run.
TEST(GlassTemplate, ReportsProgressUpToOne)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 6);
    std::vector<double> seen;
    dfx::GlassTemplateSettings s = small_settings();
    s.progress = [&](double f) { seen.push_back(f); };
    dfx::GlassTemplateResult r;
    ASSERT_TRUE(dfx::glass_template(r, band_template({ 0.0f, 0.5f, 1.0f }), background, s))
        << r.geterror();
    ASSERT_GE(seen.size(), 4u);
    for (size_t k = 1; k < seen.size(); ++k)
        EXPECT_GE(seen[k], seen[k - 1]);
    EXPECT_GE(seen.front(), 0.0);
    EXPECT_EQ(seen.back(), 1.0);
}

// Bad input: a template of another size is resampled (nearest neighbour, so
// no grey fringe appears between black and white), with a warning.
TEST(GlassTemplate, TemplateOfAnotherSizeIsResampledWithAWarning)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 1);
    const ImageBuf templ = band_template({ 0.0f, 1.0f }, 30, 20); // black | white, 4× smaller
    const GlassRun r = run(templ, background, small_settings());
    ASSERT_TRUE(r.ok) << r.error;
    EXPECT_TRUE(r.report.template_resampled);
    EXPECT_TRUE(contains(r.warnings, "resampled"));
    EXPECT_EQ(r.final_image.spec().width, W);
    EXPECT_EQ(r.passes.spec().height, H);
    EXPECT_EQ(r.report.grey_pixels, 0u); // nearest neighbour: no invented grey
    EXPECT_EQ(r.report.black_pixels, size_t(W / 2 * H));
}

TEST(GlassTemplate, EmptyTemplateFailsWithAMessage)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 1);
    const GlassRun r = run(ImageBuf(), background, small_settings());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("template is empty"), std::string::npos) << r.error;
}

TEST(GlassTemplate, DensityAboveTheDropletLimitFailsWithAMessage)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 1);
    dfx::GlassTemplateSettings s = small_settings();
    s.max_droplets = 10; // 0.4·9600 grey px / (π·E[r²] ≈ 39 px²) ≈ 98 droplets needed
    const GlassRun r = run(uniform_template(0.5f), background, s);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("max_droplets=10"), std::string::npos) << r.error;
}

TEST(GlassTemplate, InvertedThresholdsFailWithAMessage)
{
    const ImageBuf background = dfx_test::make_noise(W, H, 3, 1);
    dfx::GlassTemplateSettings s = small_settings();
    s.black_below = 0.8f;
    s.white_above = 0.2f;
    const GlassRun r = run(uniform_template(0.5f), background, s);
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.error.find("black_below"), std::string::npos) << r.error;
}
