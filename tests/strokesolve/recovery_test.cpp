// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve on synthetic scenes made with paper eq. 1 (synthetic_scene.h):
// the oracle is the known E_sun, L_env, albedo and specular that made the photo.
#include <cmath>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebufalgo.h>

#include <dfx/layouts.h>
#include <dfx/metadata.h>

#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

// Two materials: left half label 1, right half label 2, on every covered pixel.
int
halves(int x, int, const V3d&, const V3d& P)
{
    return P.x < 0 ? 1 : 2;
    (void)x;
}

struct Recovery {
    double worst_aE = 0, worst_aL = 0; // max relative error of a·E, a·L (per pixel)
    double worst_mean_aE = 0, worst_mean_aL = 0; // max over materials/channels, of means
};

Recovery
compare(const Scene& sc, const Truth& truth, const dfx::StrokeSolveResult& r)
{
    Recovery out;
    std::vector<std::array<double, 6>> sum_est(truth.albedo.size()), sum_true(truth.albedo.size());
    for (size_t p = 0; p < r.albedo.size(); ++p) {
        const int m = r.material[p];
        for (int c = 0; c < 3; ++c) {
            const double aE = r.albedo[p][c] * r.E_sun[c], aL = r.albedo[p][c] * r.L_env[c];
            const double tE = truth.albedo[m][c] * truth.E[c], tL = truth.albedo[m][c] * truth.L[c];
            out.worst_aE = std::max(out.worst_aE, std::abs(aE - tE) / tE);
            out.worst_aL = std::max(out.worst_aL, std::abs(aL - tL) / tL);
            sum_est[m][c] += aE, sum_est[m][3 + c] += aL;
            sum_true[m][c] += tE, sum_true[m][3 + c] += tL;
        }
    }
    for (size_t m = 1; m < sum_true.size(); ++m)
        for (int c = 0; c < 3; ++c) {
            if (sum_true[m][c] == 0)
                continue;
            out.worst_mean_aE = std::max(
                out.worst_mean_aE, std::abs(sum_est[m][c] - sum_true[m][c]) / sum_true[m][c]);
            out.worst_mean_aL = std::max(out.worst_mean_aL,
                std::abs(sum_est[m][3 + c] - sum_true[m][3 + c]) / sum_true[m][3 + c]);
        }
    (void)sc;
    return out;
}

dfx::StrokeSolveSettings
given_sun(const Truth& t)
{
    dfx::StrokeSolveSettings o;
    o.sundir = t.sundir;
    return o;
}

// Every output pixel finite; albedo, specular and mask in [0,1] (the box of eq. 3).
void
expect_clean_output(const OIIO::ImageBuf& dst)
{
    ASSERT_EQ(dst.nchannels(), int(dfx::k_solve_layout.size()));
    EXPECT_EQ(dst.spec().channelnames[0], "albedo.R");
    EXPECT_EQ(dst.spec().channelnames[8], "sky.V");
    EXPECT_EQ(dst.spec().channelnames[9], "bounce.R");
    EXPECT_EQ(dst.spec().channelnames[3], "specular.k");
    EXPECT_EQ(dst.spec().channelnames[4], "stroke.mask");
    std::vector<float> px(size_t(dst.spec().width) * dst.spec().height * dst.nchannels());
    dst.get_pixels(dst.roi(), OIIO::TypeFloat, px.data());
    for (float v : px) {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_GE(v, 0.0f);
        ASSERT_LE(v, 1.0f);
    }
}

struct SolveRun {
    OIIO::ImageBuf dst;
    dfx::StrokeSolveResult r;
    std::string error;
    bool ok = false;
};

SolveRun
run(const Scene& sc, const dfx::StrokeSolveSettings& o)
{
    SolveRun out;
    out.ok = dfx::stroke_solve(out.r, sc.photo, sc.proxy, sc.strokes, o);
    out.dst = out.r.solve;
    out.error = out.r.geterror();
    return out;
}

bool
has_warning(const dfx::StrokeSolveResult& r, const std::string& text)
{
    for (const auto& w : r.warnings())
        if (w.find(text) != std::string::npos)
            return true;
    return false;
}

} // namespace

// Noise-free eq. 1 images with two materials and specular: the identifiable
// quantities a·E_sun and a·L_env (per pixel, per channel) come back within 1e-3
// relative (the issue's tolerance; the solver's own floor is ~1e-7, float photo).
// The truth is not in the gauge's frame here, so its highlights are not the gauge's
// sun colour: specular_colour=free (the default S = E is tested on a scene in the
// gauge's frame, MeanAlbedoGaugeRecoversLights).
dfx::StrokeSolveSettings
free_colour(const Truth& t)
{
    dfx::StrokeSolveSettings o = given_sun(t);
    o.specular_colour = dfx::SpecularColour::Free;
    return o;
}

TEST(StrokeSolveRecovery, SphereNoiseFree)
{
    Truth truth;
    truth.k = { 0, 0.04, 0.02 };
    const Scene sc = make_scene(sphere(), truth, halves);
    const SolveRun r = run(sc, free_colour(truth));
    ASSERT_TRUE(r.ok) << r.error;
    const Recovery rec = compare(sc, truth, r.r);
    std::printf("sphere noise-free: max rel. error a*E %.2e, a*L %.2e, %d iterations\n",
        rec.worst_aE, rec.worst_aL, r.r.iterations);
    EXPECT_LE(rec.worst_aE, 1e-3);
    EXPECT_LE(rec.worst_aL, 1e-3);
    EXPECT_TRUE(r.r.converged);
    expect_clean_output(r.dst);
}

TEST(StrokeSolveRecovery, CylinderNoiseFree)
{
    Truth truth;
    truth.k = { 0, 0.03, 0.05 };
    const Scene sc = make_scene(cylinder(), truth, halves);
    const SolveRun r = run(sc, free_colour(truth));
    ASSERT_TRUE(r.ok) << r.error;
    const Recovery rec = compare(sc, truth, r.r);
    std::printf("cylinder noise-free: max rel. error a*E %.2e, a*L %.2e, %d iterations\n",
        rec.worst_aE, rec.worst_aL, r.r.iterations);
    EXPECT_LE(rec.worst_aE, 1e-3);
    EXPECT_LE(rec.worst_aL, 1e-3);
    expect_clean_output(r.dst);
}

// 1 % multiplicative Gaussian noise: the per-material means of a·E and a·L within 3 %.
TEST(StrokeSolveRecovery, OnePercentNoise)
{
    for (const Shape& shape : { sphere(), cylinder() }) {
        Truth truth;
        truth.k = { 0, 0.04, 0.02 };
        const Scene sc = make_scene(shape, truth, halves, 0.01, 7);
        const SolveRun r = run(sc, free_colour(truth));
        ASSERT_TRUE(r.ok) << r.error;
        const Recovery rec = compare(sc, truth, r.r);
        std::printf("%s 1%% noise: rel. error of material means a*E %.2e, a*L %.2e "
                    "(per-pixel max %.2e, %.2e), %d iterations\n",
            shape.kind == Shape::Sphere ? "sphere" : "cylinder", rec.worst_mean_aE,
            rec.worst_mean_aL, rec.worst_aE, rec.worst_aL, r.r.iterations);
        EXPECT_LE(rec.worst_mean_aE, 0.03);
        EXPECT_LE(rec.worst_mean_aL, 0.03);
        expect_clean_output(r.dst);
    }
}

// When the true scene satisfies the default gauge (total irradiance on the mean
// stroke normal neutral, mean stroke albedo luminance 0.25), E_sun and L_env
// themselves come back (1e-3 relative).
TEST(StrokeSolveRecovery, MeanAlbedoGaugeRecoversLights)
{
    Truth truth;
    truth.k = { 0, 0.03, 0.03 };
    const auto luminance = [](const std::array<double, 3>& a) {
        return 0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2];
    };
    truth.albedo[1] = { 0.30, 0.25, 0.12 };
    truth.albedo[2] = { 0.20, 0.26, 0.35 };
    for (int m = 1; m <= 2; ++m) {
        const double f = 0.25 / luminance(truth.albedo[m]);
        for (double& v : truth.albedo[m])
            v *= f;
    }
    // Mean normal of the stroke pixels (every hit pixel is a stroke here).
    const Scene probe = make_scene(sphere(), truth, halves);
    V3d sum(0, 0, 0);
    for (size_t i = 0; i < probe.label.size(); ++i)
        if (probe.label[i] > 0)
            sum += probe.normal[i];
    const V3d mean_normal = sum.normalized();
    const double cos_bar = std::max(0.0, mean_normal.dot(truth.sundir.normalized()));
    const double total = 3.0;
    truth.L = { 0.20, 0.26, 0.34 };
    for (int c = 0; c < 3; ++c)
        truth.E[c] = (total - k_pi * truth.L[c]) / cos_bar;
    const Scene sc = make_scene(sphere(), truth, halves);
    const SolveRun r = run(sc, given_sun(truth)); // default specular_colour=sun
    ASSERT_TRUE(r.ok) << r.error;
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(r.r.E_sun[c], truth.E[c], 1e-3 * truth.E[c]) << c;
        EXPECT_NEAR(r.r.L_env[c], truth.L[c], 1e-3 * truth.L[c]) << c;
    }
    const Recovery rec = compare(sc, truth, r.r);
    EXPECT_LE(rec.worst_aE, 1e-3);
    EXPECT_LE(rec.worst_aL, 1e-3);
    // With 1 % noise, the default mode: material means of a·E, a·L within 3 %.
    const Scene noisy = make_scene(sphere(), truth, halves, 0.01, 9);
    const SolveRun rn = run(noisy, given_sun(truth));
    ASSERT_TRUE(rn.ok) << rn.error;
    const Recovery recn = compare(noisy, truth, rn.r);
    std::printf("gauge-frame sphere, specular_colour=sun, 1%% noise: material means a*E %.2e, "
                "a*L %.2e\n",
        recn.worst_mean_aE, recn.worst_mean_aL);
    EXPECT_LE(recn.worst_mean_aE, 0.03);
    EXPECT_LE(recn.worst_mean_aL, 0.03);
}

// gauge=region with the true albedo of one label: absolute E_sun, L_env come back.
TEST(StrokeSolveRecovery, RegionGaugeRecoversLights)
{
    Truth truth;
    truth.k = { 0, 0.02, 0.04 };
    const Scene sc = make_scene(cylinder(), truth, halves);
    dfx::StrokeSolveSettings o = given_sun(truth);
    o.gauge = dfx::GaugeMode::Region;
    o.gauge_label = 2;
    o.known_albedo = truth.albedo[2];
    const SolveRun r = run(sc, o);
    ASSERT_TRUE(r.ok) << r.error;
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(r.r.E_sun[c], truth.E[c], 1e-3 * truth.E[c]) << c;
        EXPECT_NEAR(r.r.L_env[c], truth.L[c], 1e-3 * truth.L[c]) << c;
    }
    // Metadata carries the same numbers.
    std::vector<float> E;
    ASSERT_TRUE(dfx::get_float_array(r.dst.spec(), "dfx:Esun", E, 3));
    EXPECT_NEAR(E[0], r.r.E_sun[0], 1e-5 * r.r.E_sun[0]);
}

// The box 0 ≤ a, k ≤ 1 holds even when the gauge asks for a mean albedo that pushes
// the brighter material past 1 (it is clamped, not exceeded), and when specular is strong.
TEST(StrokeSolveRecovery, BoundsHold)
{
    Truth truth;
    truth.k = { 0, 0.3, 0.6 };
    const Scene sc = make_scene(sphere(), truth, halves, 0.01, 3);
    dfx::StrokeSolveSettings o = given_sun(truth);
    o.mean_albedo = 0.95;
    o.max_iterations = 8; // the box holds at every iterate; no need to converge
    const SolveRun r = run(sc, o);
    ASSERT_TRUE(r.ok) << r.error;
    for (size_t p = 0; p < r.r.albedo.size(); ++p) {
        for (int c = 0; c < 3; ++c) {
            EXPECT_GE(r.r.albedo[p][c], 0.0f);
            EXPECT_LE(r.r.albedo[p][c], 1.0f);
        }
        EXPECT_GE(r.r.specular[p], 0.0f);
        EXPECT_LE(r.r.specular[p], 1.0f);
    }
    expect_clean_output(r.dst);
}

// Algorithm 1 stops by the threshold T (err_i ≤ T) or at the cap.
TEST(StrokeSolveRecovery, StopsByThresholdOrCap)
{
    Truth truth;
    truth.k = { 0, 0.04, 0.02 };
    const Scene sc = make_scene(sphere(), truth, halves, 0.01, 5);
    dfx::StrokeSolveSettings o = given_sun(truth);
    o.threshold = 1e-6;
    const SolveRun by_t = run(sc, o);
    ASSERT_TRUE(by_t.ok) << by_t.error;
    EXPECT_TRUE(by_t.r.converged);
    EXPECT_LE(by_t.r.last_change, o.threshold);
    EXPECT_LT(by_t.r.iterations, o.max_iterations);
    EXPECT_FALSE(has_warning(by_t.r, "iteration cap"));

    o.threshold = 0.0;
    o.max_iterations = 3;
    const SolveRun by_cap = run(sc, o);
    ASSERT_TRUE(by_cap.ok) << by_cap.error;
    EXPECT_FALSE(by_cap.r.converged);
    EXPECT_EQ(by_cap.r.iterations, 3);
    EXPECT_GT(by_cap.r.last_change, 0.0);
    EXPECT_TRUE(has_warning(by_cap.r, "iteration cap reached"));
    expect_clean_output(by_cap.dst);
}

// The paper's alternation is block-coordinate descent on one objective: eq. 3 (a
// proximal step, γ2) and eq. 4 (exact) each minimise J = data + γ1/γ3 smoothness over
// a fixed feasible set (the gauge is an equality inside the blocks), so J never
// increases. Oracle: that property, on a scene where Algorithm 1 must travel (1 %
// noise, specular, the sun given 3° off the truth, so the initialisation is not the
// answer), in both gauges. Tolerance 1e-12 relative: double rounding of the sums.
TEST(StrokeSolveRecovery, ObjectiveNeverIncreases)
{
    Truth truth;
    truth.k = { 0, 0.05, 0.03 };
    const Scene sc = make_scene(sphere(), truth, halves, 0.01, 17);
    for (bool region : { false, true }) {
        dfx::StrokeSolveSettings o = given_sun(truth);
        const V3d e1 = o.sundir->cross(V3d(0, 1, 0)).normalized();
        o.sundir = (*o.sundir + std::tan(3.0 * k_pi / 180.0) * e1).normalized();
        o.threshold = 0.0;
        o.max_iterations = 12;
        if (region) {
            o.gauge = dfx::GaugeMode::Region;
            o.gauge_label = 1;
            o.known_albedo = truth.albedo[1];
        }
        const SolveRun r = run(sc, o);
        ASSERT_TRUE(r.ok) << r.error;
        ASSERT_EQ(r.r.objective.size(), size_t(2 * o.max_iterations));
        int increases = 0;
        for (size_t i = 1; i < r.r.objective.size(); ++i)
            if (r.r.objective[i] > r.r.objective[i - 1] * (1.0 + 1e-12))
                ++increases;
        std::printf("gauge=%s: J %.6g -> %.6g over %d iterations, %d increase(s)\n",
            region ? "region" : "mean_albedo", r.r.objective.front(), r.r.objective.back(),
            r.r.iterations, increases);
        EXPECT_EQ(increases, 0);
        EXPECT_LT(r.r.objective.back(), r.r.objective.front()); // it did travel
    }
}

// docs/design.md §1 determinism: the FISTA sweep, the gauge projection's sums and the sun
// search run on TBB over fixed blocks combined in block order, so 1 and 3 threads give
// bit-identical lights, albedos and output pixels. Oracle: the 1-thread run.
TEST(StrokeSolveRecovery, DeterministicForAnyThreadCount)
{
    Truth truth;
    truth.k = { 0, 0.05, 0.03 };
    const Scene sc = make_scene(sphere(), truth, halves, 0.01, 23);
    dfx::StrokeSolveSettings o;
    o.sun = dfx::SunMode::Auto;
    o.max_iterations = 6;
    dfx::StrokeSolveResult r1, r3;
    ASSERT_TRUE(dfx::stroke_solve(r1, sc.photo, sc.proxy, sc.strokes, o, {}, 1)) << r1.geterror();
    ASSERT_TRUE(dfx::stroke_solve(r3, sc.photo, sc.proxy, sc.strokes, o, {}, 3)) << r3.geterror();
    const OIIO::ImageBuf &d1 = r1.solve, &d3 = r3.solve;
    EXPECT_EQ(r1.iterations, r3.iterations);
    for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(r1.E_sun[c], r3.E_sun[c]);
        EXPECT_EQ(r1.L_env[c], r3.L_env[c]);
    }
    EXPECT_EQ(r1.sundir, r3.sundir);
    ASSERT_EQ(r1.albedo.size(), r3.albedo.size());
    size_t differing = 0;
    for (size_t p = 0; p < r1.albedo.size(); ++p)
        differing += r1.albedo[p] != r3.albedo[p] || r1.specular[p] != r3.specular[p];
    EXPECT_EQ(differing, 0u);
    const auto compare = OIIO::ImageBufAlgo::compare(d1, d3, 0.0f, 0.0f);
    EXPECT_EQ(compare.maxerror, 0.0);
}
