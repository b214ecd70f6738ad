// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve: the bad-input list and the stated warnings. Each case
// gives a clear error naming the input, or a warning, and never a NaN in any output.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebufalgo.h>

#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

int
halves(int, int, const V3d&, const V3d& P)
{
    return P.x < 0 ? 1 : 2;
}

struct Outcome {
    bool ok = false;
    std::string error;
    dfx::StrokeSolveResult r;
    OIIO::ImageBuf dst;
};

Outcome
run_solve(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& strokes,
    const dfx::StrokeSolveSettings& o)
{
    Outcome out;
    out.ok = dfx::stroke_solve(out.r, photo, proxy, strokes, o);
    out.dst = out.r.solve;
    out.error = out.r.geterror();
    return out;
}

/// The solve with the true sun unless the settings name one.
Outcome
solve(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& strokes,
    dfx::StrokeSolveSettings o = {})
{
    if (!o.sun && !o.sundir && !o.sun_azimuth)
        o.sundir = Truth().sundir;
    return run_solve(photo, proxy, strokes, o);
}

bool
warned(const Outcome& o, const std::string& text)
{
    for (const auto& w : o.r.warnings())
        if (w.find(text) != std::string::npos)
            return true;
    return false;
}

void
expect_finite(const Outcome& o)
{
    ASSERT_TRUE(o.ok) << o.error;
    std::vector<float> px(size_t(o.dst.spec().width) * o.dst.spec().height * o.dst.nchannels());
    o.dst.get_pixels(o.dst.roi(), OIIO::TypeFloat, px.data());
    for (float v : px)
        ASSERT_TRUE(std::isfinite(v));
    for (double v : o.r.E_sun)
        ASSERT_TRUE(std::isfinite(v));
    for (double v : o.r.L_env)
        ASSERT_TRUE(std::isfinite(v));
}

void
set_pixel(OIIO::ImageBuf& buf, int x, int y, int channel, float value)
{
    std::vector<float> px(buf.nchannels());
    buf.getpixel(x, y, px.data(), buf.nchannels());
    px[channel] = value;
    buf.setpixel(x, y, px.data(), buf.nchannels());
}

double
max_rel_error_aE(const Outcome& o, const Truth& t)
{
    double worst = 0;
    for (size_t p = 0; p < o.r.albedo.size(); ++p)
        for (int c = 0; c < 3; ++c) {
            const double est = o.r.albedo[p][c] * o.r.E_sun[c];
            const double ref = t.albedo[o.r.material[p]][c] * t.E[c];
            worst = std::max(worst, std::abs(est - ref) / ref);
        }
    return worst;
}

/// Multiply each pixel by 1 + relative·n, n a unit Gaussian field smoothed by a w × w
/// box (the sum of w² independent unit Gaussians over w, so its std stays 1):
/// noise correlated over w pixels, as a lens blur or demosaicing leaves it.
void
add_box_noise(OIIO::ImageBuf& photo, double relative, int w, unsigned seed)
{
    const int W = photo.spec().width, H = photo.spec().height, C = photo.nchannels();
    const int PW = W + w, PH = H + w;
    std::mt19937 rng(seed);
    std::normal_distribution<double> gauss(0.0, 1.0);
    std::vector<double> white(size_t(PW) * PH * C);
    for (double& v : white)
        v = gauss(rng);
    std::vector<float> px(size_t(W) * H * C);
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, px.data());
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            for (int c = 0; c < C; ++c) {
                double sum = 0;
                for (int j = 0; j < w; ++j)
                    for (int i = 0; i < w; ++i)
                        sum += white[(size_t(y + j) * PW + (x + i)) * C + c];
                px[(size_t(y) * W + x) * C + c] *= float(1.0 + relative * sum / w);
            }
    photo.set_pixels(photo.roi(), OIIO::TypeFloat, px.data());
}

} // namespace

TEST(StrokeSolveLabels, Decoding)
{
    // README encoding: label = round(v·255); 1..127 lit, 129..255 shadow of label−128.
    int m;
    bool shadow;
    dfx::decode_stroke_label(0.0f, m, shadow);
    EXPECT_EQ(m, 0);
    dfx::decode_stroke_label(1.0f / 255, m, shadow);
    EXPECT_EQ(m, 1);
    EXPECT_FALSE(shadow);
    dfx::decode_stroke_label(2.0f / 255, m, shadow);
    EXPECT_EQ(m, 2);
    dfx::decode_stroke_label(129.0f / 255, m, shadow);
    EXPECT_EQ(m, 1);
    EXPECT_TRUE(shadow);
    dfx::decode_stroke_label(130.4f / 255, m, shadow); // rounding
    EXPECT_EQ(m, 2);
    EXPECT_TRUE(shadow);
    dfx::decode_stroke_label(128.0f / 255, m, shadow); // not a material
    EXPECT_EQ(m, 0);
    dfx::decode_stroke_label(std::nanf(""), m, shadow);
    EXPECT_EQ(m, 0);
}

TEST(StrokeSolveBadInput, NoStrokes)
{
    const Scene sc
        = make_scene(sphere(), Truth(), [](int, int, const V3d&, const V3d&) { return 0; });
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("strokes: no stroke pixels"), std::string::npos) << o.error;
}

TEST(StrokeSolveBadInput, StrokesOutsideTheProxy)
{
    Truth truth;
    Scene sc = make_scene(sphere(), truth, halves);
    // Paint strokes over the background corner (A = 0 there).
    for (int y = 0; y < 6; ++y)
        for (int x = 0; x < 6; ++x)
            set_pixel(sc.strokes, x, y, 0, 1.0f / 255);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(warned(o, "outside the proxy")) << o.r.warnings().size();
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3); // the dropped pixels do not bias it

    // Only off-proxy strokes: nothing usable, a clear error.
    OIIO::ImageBuf only_outside(sc.strokes.spec());
    OIIO::ImageBufAlgo::zero(only_outside);
    for (int y = 0; y < 6; ++y)
        for (int x = 0; x < 6; ++x)
            set_pixel(only_outside, x, y, 0, 1.0f / 255);
    const Outcome none = solve(sc.photo, sc.proxy, only_outside);
    EXPECT_FALSE(none.ok);
    EXPECT_NE(none.error.find("none of the"), std::string::npos) << none.error;
}

TEST(StrokeSolveBadInput, NonUnitNormalsAreRenormalisedWithWarning)
{
    Truth truth;
    Scene sc = make_scene(sphere(), truth, halves);
    OIIO::ImageBuf scaled = sc.proxy;
    OIIO::ImageBufAlgo::mul(scaled, sc.proxy, { 1.1f, 1.1f, 1.1f, 1.0f, 1.0f, 1.0f, 1.0f });
    const Outcome o = solve(sc.photo, scaled, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(warned(o, "not unit length"));
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3);
}

TEST(StrokeSolveBadInput, NaNNormalUnderAStroke)
{
    Scene sc = make_scene(sphere(), Truth(), halves);
    set_pixel(sc.proxy, sc.width / 2, sc.height / 2, 1, std::nanf(""));
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("proxy: the normal N is NaN"), std::string::npos) << o.error;
    EXPECT_NE(o.error.find("x=64, y=48"), std::string::npos) << o.error;
}

TEST(StrokeSolveBadInput, NaNAndInfPhotoPixels)
{
    Truth truth;
    Scene sc = make_scene(sphere(), truth, halves);
    set_pixel(sc.photo, 60, 40, 0, std::nanf("")); // a stroke pixel
    set_pixel(sc.photo, 70, 50, 2, std::numeric_limits<float>::infinity()); // a stroke pixel
    set_pixel(sc.photo, 2, 2, 1, std::nanf("")); // background
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(warned(o, "photo: 2 stroke pixel(s) are NaN or Inf"));
    EXPECT_TRUE(warned(o, "albedo texture: 2 proxy pixel(s)"));
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3);
}

TEST(StrokeSolveBadInput, MismatchedSizes)
{
    const Scene sc = make_scene(sphere(), Truth(), halves);
    const Scene small = make_scene(sphere(), Truth(), halves, 0.0, 1, 64, 48);
    Outcome o = solve(sc.photo, small.proxy, sc.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("size mismatch: photo is 128x96 but proxy is 64x48"), std::string::npos)
        << o.error;
    o = solve(sc.photo, sc.proxy, small.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("strokes is 64x48"), std::string::npos) << o.error;
}

TEST(StrokeSolveBadInput, MissingProxyChannel)
{
    const Scene sc = make_scene(sphere(), Truth(), halves);
    OIIO::ImageBuf renamed = sc.proxy;
    renamed.specmod().channelnames[6] = "alpha";
    const Outcome o = solve(sc.photo, renamed, sc.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("proxy has no channel 'A'"), std::string::npos) << o.error;
}

TEST(StrokeSolveBadInput, SunBelowTheHorizon)
{
    Truth truth;
    truth.sundir = V3d(0.3, -0.2, 0.93).normalized(); // lights the sphere's lower front
    const Scene sc = make_scene(sphere(), truth, halves);
    dfx::StrokeSolveSettings opt;
    opt.sundir = truth.sundir;
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes, opt);
    expect_finite(o);
    EXPECT_TRUE(warned(o, "below the horizon"));
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3); // the model still holds
}

TEST(StrokeSolveBadInput, ZeroSunDirection)
{
    const Scene sc = make_scene(sphere(), Truth(), halves);
    dfx::StrokeSolveSettings opt;
    opt.sundir = V3d(0, 0, 0);
    const Outcome o = run_solve(sc.photo, sc.proxy, sc.strokes, opt);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("sun direction"), std::string::npos) << o.error;
}

TEST(StrokeSolveBadInput, Label128IsIgnoredWithWarning)
{
    Scene sc = make_scene(sphere(), Truth(), halves);
    set_pixel(sc.strokes, 64, 48, 0, 128.0f / 255);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(warned(o, "label 128"));
}

// A plane facing the camera, no shadow strokes: n·l and C are the same for every
// pixel, so only E·cos + C·L is identifiable. The warning names the cause and the
// prior fixes the split: E·cos̄ / (E·cos̄ + C̄·L) = sun_fraction in every channel.
TEST(StrokeSolveWarnings, NotSeparableUsesTheSunFractionPrior)
{
    Truth truth;
    const Scene sc = make_scene(plane(), truth, halves);
    dfx::StrokeSolveSettings opt;
    opt.sundir = truth.sundir;
    opt.sun_fraction = 0.7;
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes, opt);
    expect_finite(o);
    EXPECT_FALSE(o.r.separable);
    EXPECT_TRUE(warned(o, "not separable"));
    EXPECT_TRUE(warned(o, "no shadow strokes"));
    const double cos_bar = V3d(0, 0, 1).dot(truth.sundir);
    for (int c = 0; c < 3; ++c) {
        const double sun = o.r.E_sun[c] * cos_bar, total = sun + k_pi * o.r.L_env[c];
        EXPECT_NEAR(sun / total, 0.7, 1e-3) << c;
    }
    // The total shading a·(E cos + C L)/π still reproduces the photo (the oracle).
    for (size_t p = 0; p < o.r.albedo.size(); ++p)
        for (int c = 0; c < 3; ++c) {
            const int m = o.r.material[p];
            const double est = o.r.albedo[p][c] * (o.r.E_sun[c] * cos_bar + k_pi * o.r.L_env[c]);
            const double ref = truth.albedo[m][c] * (truth.E[c] * cos_bar + k_pi * truth.L[c]);
            ASSERT_NEAR(est, ref, 1e-3 * ref);
        }
}

// The same plane with shadow-labelled strokes of both materials: separable again,
// and a·E, a·L come back (1e-3).
TEST(StrokeSolveWarnings, ShadowStrokesMakeAPlaneSeparable)
{
    Truth truth;
    const Scene sc = make_scene(plane(), truth, [](int, int y, const V3d&, const V3d& P) {
        const int material = P.x < 0 ? 1 : 2;
        return y < 30 ? material + 128 : material; // top rows in shadow
    });
    dfx::StrokeSolveSettings opt;
    opt.sundir = truth.sundir;
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes, opt);
    expect_finite(o);
    EXPECT_TRUE(o.r.separable);
    EXPECT_FALSE(warned(o, "not separable"));
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3);
    for (size_t p = 0; p < o.r.albedo.size(); ++p)
        for (int c = 0; c < 3; ++c) {
            const double est = o.r.albedo[p][c] * o.r.L_env[c];
            const double ref = truth.albedo[o.r.material[p]][c] * truth.L[c];
            ASSERT_NEAR(est, ref, 1e-3 * ref);
        }
}

// A sun bluer than the sky contradicts E_R ≥ E_G ≥ E_B, L_R ≤ L_G ≤ L_B: the
// constraint is active at the optimum and says so; the default scene does not warn.
TEST(StrokeSolveWarnings, ColourOrderConstraintActive)
{
    Truth truth;
    truth.E = { 2.2, 2.6, 3.0 };
    truth.L = { 0.34, 0.26, 0.20 };
    const Scene sc = make_scene(sphere(), truth, halves);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(o.r.order_active);
    EXPECT_TRUE(warned(o, "colour-order constraint is active"));
    // The result obeys the constraints (closed, margin ε).
    EXPECT_GE(o.r.E_sun[0], o.r.E_sun[1]);
    EXPECT_GE(o.r.E_sun[1], o.r.E_sun[2]);
    EXPECT_LE(o.r.L_env[0], o.r.L_env[1]);
    EXPECT_LE(o.r.L_env[1], o.r.L_env[2]);

    const Scene ok_scene = make_scene(sphere(), Truth(), halves);
    const Outcome fine = solve(ok_scene.photo, ok_scene.proxy, ok_scene.strokes);
    expect_finite(fine);
    EXPECT_FALSE(fine.r.order_active);
    EXPECT_FALSE(warned(fine, "colour-order"));
}

// A photo that sits on a bound is not a photo that disagrees with it. Oracle: a sky
// with no red (L_R = 0, on the bound L_R >= 0) under 1 % noise. About half the seeds
// put the unbounded optimum below 0, so the bound binds, but what it adds to the fit
// is noise (chi-squared with one degree of freedom): no warning, and -v says it. The
// same noise on a sun bluer than the sky still warns.
TEST(StrokeSolveWarnings, ABoundThePhotoSitsOnIsNotADisagreement)
{
    Truth on_bound;
    on_bound.L = { 0.0, 0.26, 0.34 };
    int bound_seen = 0;
    for (unsigned seed = 1; seed <= 6; ++seed) {
        const Scene sc = make_scene(sphere(), on_bound, halves, 0.01, seed);
        const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
        expect_finite(o);
        EXPECT_FALSE(o.r.order_active) << "seed " << seed << ": " << o.r.order_active_which;
        EXPECT_FALSE(warned(o, "colour-order")) << "seed " << seed;
        for (const auto& i : o.r.infos())
            if (i.find("the photo is consistent with it") != std::string::npos)
                ++bound_seen;
    }
    std::printf("L_R = 0 under 1%% noise: the bound binds for %d of 6 seeds\n", bound_seen);
    EXPECT_GE(bound_seen, 1) << "no seed put the lights on the bound: the case is not tested";

    Truth bluer_sun;
    bluer_sun.E = { 2.2, 2.6, 3.0 };
    bluer_sun.L = { 0.34, 0.26, 0.20 };
    const Scene sc = make_scene(sphere(), bluer_sun, halves, 0.01, 1);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(o.r.order_active);
    EXPECT_TRUE(warned(o, "colour-order constraint is active"));
    EXPECT_TRUE(warned(o, "residual variances"));
}

// The colour-order test with correlated residuals. Oracle: the variance of a sum over
// noise smoothed by a w × w box is w² times the independent one (the sum of its
// autocorrelation), so what the bounds add, in units of the per-value variance, is
// inflated by up to w² = 16 for w = 4. On the sky with no red (L_R = 0, on the bound)
// the iid statistic then passes the 99 % level for some seeds: false alarms. The block
// factor κ is ≈ 1 for independent noise and well above 1, below w² (the per-pixel albedo
// absorbs part of the smooth noise, so the residual is less correlated than the
// noise), for the box noise; divided by it, no seed warns. The bluer sun under the
// same correlated noise still warns.
TEST(StrokeSolveWarnings, CorrelatedNoiseIsNotTakenForADisagreement)
{
    Truth on_bound;
    on_bound.L = { 0.0, 0.26, 0.34 };
    std::vector<double> kappa_iid, kappa_box;
    int binds = 0, iid_would_warn = 0;
    for (unsigned seed = 1; seed <= 6; ++seed) {
        const Scene iid = make_scene(sphere(), on_bound, halves, 0.01, seed);
        const Outcome a = solve(iid.photo, iid.proxy, iid.strokes);
        expect_finite(a);
        if (a.r.order_excess_variances > 0)
            kappa_iid.push_back(a.r.order_variance_factor);

        Scene box = make_scene(sphere(), on_bound, halves);
        add_box_noise(box.photo, 0.01, 4, seed);
        const Outcome b = solve(box.photo, box.proxy, box.strokes);
        expect_finite(b);
        EXPECT_FALSE(b.r.order_active) << "seed " << seed << ": " << b.r.order_active_which;
        EXPECT_FALSE(warned(b, "colour-order")) << "seed " << seed;
        if (b.r.order_excess_variances > 0) {
            ++binds;
            kappa_box.push_back(b.r.order_variance_factor);
            if (b.r.order_excess_variances > 6.635)
                ++iid_would_warn;
        }
        std::printf("seed %u: iid noise excess %.3g kappa %.3g; 4x4 box noise excess %.3g kappa "
                    "%.3g\n",
            seed, a.r.order_excess_variances, a.r.order_variance_factor, b.r.order_excess_variances,
            b.r.order_variance_factor);
    }
    ASSERT_GE(binds, 2) << "the bound seldom binds: the case is not tested";
    EXPECT_GE(iid_would_warn, 1) << "the independent-residual test never fails here, so this "
                                    "case cannot show what the factor does";
    for (double k : kappa_iid)
        EXPECT_TRUE(k > 0.3 && k < 3.0) << "independent noise: kappa " << k;
    for (double k : kappa_box)
        EXPECT_TRUE(k > 2.0 && k < 16.0) << "4x4 box noise: kappa " << k;

    Truth bluer_sun;
    bluer_sun.E = { 2.2, 2.6, 3.0 };
    bluer_sun.L = { 0.34, 0.26, 0.20 };
    Scene sc = make_scene(sphere(), bluer_sun, halves);
    add_box_noise(sc.photo, 0.01, 4, 1);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    expect_finite(o);
    EXPECT_TRUE(o.r.order_active);
    EXPECT_TRUE(warned(o, "colour-order constraint is active"));
}

// Oracle: the README's encoding (label/255). A float EXR with the raw labels 1.0 and
// 2.0 is refused with a message naming the values found and the encoding expected (it
// used to read 1.0 as material 127 in shadow and drop 2.0 silently).
TEST(StrokeSolveBadInput, RawLabelsInAFloatImageAreAnError)
{
    Scene sc = make_scene(sphere(), Truth(), halves);
    OIIO::ImageBuf raw = sc.strokes;
    OIIO::ImageBufAlgo::mul(raw, sc.strokes, 255.0f); // labels 1, 2 as raw values
    const Outcome o = solve(sc.photo, sc.proxy, raw);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("values outside the stroke encoding"), std::string::npos) << o.error;
    EXPECT_NE(o.error.find("2 ("), std::string::npos) << o.error; // the value 2 is named
    EXPECT_NE(o.error.find("label/255"), std::string::npos) << o.error;
    // Only 1.0 (which is label 255, material 127 in shadow): whole numbers look like raw labels.
    OIIO::ImageBuf ones = sc.strokes;
    OIIO::ImageBufAlgo::clamp(ones, sc.strokes, 0.0f, 1.0f / 255.0f);
    OIIO::ImageBufAlgo::mul(ones, ones, 255.0f);
    const Outcome o1 = solve(sc.photo, sc.proxy, ones);
    EXPECT_FALSE(o1.ok);
    EXPECT_NE(o1.error.find("whole number"), std::string::npos) << o1.error;
    // Values between the steps (e.g. a resampled or blurred stroke image).
    OIIO::ImageBuf between = sc.strokes;
    OIIO::ImageBufAlgo::mul(between, sc.strokes, 1.5f); // 1.5/255, 3/255
    const Outcome o2 = solve(sc.photo, sc.proxy, between);
    EXPECT_FALSE(o2.ok);
    EXPECT_NE(o2.error.find("0.00588235"), std::string::npos) << o2.error;
}

// A zero normal where the coverage is 1 (a user proxy whose normal pass is missing
// there) has its own message, apart from NaN normals.
TEST(StrokeSolveBadInput, ZeroNormalWithFullCoverage)
{
    Scene sc = make_scene(sphere(), Truth(), halves);
    for (int k = 0; k < 3; ++k)
        set_pixel(sc.proxy, sc.width / 2, sc.height / 2, k, 0.0f);
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes);
    EXPECT_FALSE(o.ok);
    EXPECT_NE(o.error.find("the normal N is zero"), std::string::npos) << o.error;
    EXPECT_NE(o.error.find("coverage A is 1"), std::string::npos) << o.error;
    EXPECT_NE(o.error.find("x=64, y=48"), std::string::npos) << o.error;
}

// specular=0: no specular term. Oracle: an eq. 1 photo without highlights is solved
// exactly, and k is 0 on every stroke pixel.
TEST(StrokeSolveBadInput, SpecularOff)
{
    Truth truth;
    Scene sc = make_scene(sphere(), truth, halves);
    dfx::StrokeSolveSettings s;
    s.specular = false;
    const Outcome o = solve(sc.photo, sc.proxy, sc.strokes, s);
    expect_finite(o);
    for (float k : o.r.specular)
        ASSERT_EQ(k, 0.0f);
    EXPECT_LE(max_rel_error_aE(o, truth), 1e-3);
}
