// SPDX-License-Identifier: Apache-2.0
// sky=colour and sky=surroundings (docs/design.md §6.1): a sky of fixed colour,
// L_env = μ·colour, in place of the paper's colour order. Oracles: the 4-variable
// least squares solved directly (Eigen), and eq. 1 scenes (synthetic_scene.h) lit by a
// yellow sky — the light of sunlit foliage, which the colour order cannot represent.
#include <cmath>
#include <random>

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <dfx/metadata.h>

#include "light_lsq.h"
#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

double
luminance(const std::array<double, 3>& a)
{
    return 0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2];
}

// Rows of the per-channel model I = E_c x + L_c y with L = μ·colour, plus noise.
dfx::LightNormalEquations
equations(const std::array<double, 3>& E, double mu, const std::array<double, 3>& colour,
    double noise, unsigned seed, Eigen::MatrixXd* A = nullptr, Eigen::VectorXd* b = nullptr)
{
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> g(0.0, 1.0);
    dfx::LightNormalEquations ne;
    const int n = 200;
    if (A) {
        A->setZero(3 * n, 4);
        b->setZero(3 * n);
    }
    for (int i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) {
            const double x = u(rng), y = 0.2 + u(rng);
            const double v = E[c] * x + mu * colour[c] * y + noise * g(rng);
            ne.add(c, x, y, v);
            if (A) { // unknowns (E_R, E_G, E_B, μ)
                (*A)(3 * i + c, c) = x;
                (*A)(3 * i + c, 3) = colour[c] * y;
                (*b)(3 * i + c) = v;
            }
        }
    return ne;
}

} // namespace

// Interior optimum: the bounded solve with a fixed sky colour equals the unbounded
// 4-variable least squares of (E_R, E_G, E_B, μ) solved by Eigen; noise free it is
// the truth. A yellow sky (L_R > L_B) is representable, which the order is not.
TEST(LightLsqSkyColour, InteriorOptimumIsTheFourVariableLeastSquares)
{
    const std::array<double, 3> E { 3.0, 2.6, 2.2 }, colour { 1.3, 1.0, 0.4 };
    dfx::SkyColourConstraint sky;
    sky.enabled = true;
    sky.colour = colour;
    const dfx::LightSolution exact
        = dfx::solve_lights_constrained(equations(E, 0.25, colour, 0.0, 1), {}, 1e-9, {}, sky);
    ASSERT_TRUE(exact.ok);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(exact.E[c], E[c], 1e-9) << c;
        EXPECT_NEAR(exact.L[c], 0.25 * colour[c], 1e-9) << c;
    }
    Eigen::MatrixXd A;
    Eigen::VectorXd b;
    const dfx::LightNormalEquations ne = equations(E, 0.25, colour, 0.05, 2, &A, &b);
    const Eigen::VectorXd theta = A.colPivHouseholderQr().solve(b);
    const dfx::LightSolution s = dfx::solve_lights_constrained(ne, {}, 1e-9, {}, sky);
    ASSERT_TRUE(s.ok);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(s.E[c], theta(c), 1e-9) << c;
        EXPECT_NEAR(s.L[c], theta(3) * colour[c], 1e-9) << c;
        EXPECT_FALSE(s.active[size_t(c)]);
    }
    EXPECT_FALSE(s.active[3]);
    EXPECT_NEAR(s.cost, s.unconstrained_cost, 1e-9 * std::abs(s.cost));
    // The same data under the colour order: the yellow sky is clamped (a bound binds).
    const dfx::LightSolution ordered = dfx::solve_lights_constrained(ne, {}, 1e-9);
    EXPECT_TRUE(ordered.any_order_active() || ordered.active[3]);
    EXPECT_GT(ordered.cost, s.cost);
}

// A sky the data want negative: μ = 0 with its bound reported (active[3]), the sun
// then the per-channel least squares of I = E_c·x alone.
TEST(LightLsqSkyColour, NegativeSkyIsClampedAtZero)
{
    const std::array<double, 3> E { 3.0, 2.6, 2.2 }, colour { 1.3, 1.0, 0.4 };
    dfx::SkyColourConstraint sky;
    sky.enabled = true;
    sky.colour = colour;
    const dfx::LightNormalEquations ne = equations(E, -0.2, colour, 0.0, 3);
    const dfx::LightSolution s = dfx::solve_lights_constrained(ne, {}, 1e-9, {}, sky);
    ASSERT_TRUE(s.ok);
    EXPECT_TRUE(s.active[3]);
    EXPECT_FALSE(s.active[4] || s.active[5]);
    for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(s.L[c], 0.0) << c;
        EXPECT_NEAR(s.E[c], ne.xi[c] / ne.xx[c], 1e-9) << c;
    }
}

namespace {

int
halves(int, int, const V3d&, const V3d& P)
{
    return P.x < 0 ? 1 : 2;
}

// A sunlit object under a yellow-green sky (the bounce light of a meadow): E warm,
// L_R > L_B, both materials of albedo luminance 0.25 (the mean_albedo gauge's frame).
Truth
yellow_sky_truth()
{
    Truth t;
    t.E = { 3.0, 2.7, 2.2 };
    t.L = { 0.30, 0.32, 0.10 };
    t.albedo[1] = { 0.30, 0.25, 0.12 };
    t.albedo[2] = { 0.20, 0.26, 0.35 };
    for (int m = 1; m <= 2; ++m) {
        const double f = 0.25 / luminance(t.albedo[m]);
        for (double& v : t.albedo[m])
            v *= f;
    }
    return t;
}

dfx::StrokeSolveSettings
settings_for(const Truth& t)
{
    dfx::StrokeSolveSettings o;
    o.sundir = t.sundir;
    o.Cmodel = dfx::SkyModel::Hemisphere; // the scenes' C_p = π
    o.bootstrap = 0;
    o.max_iterations = 100;
    return o;
}

} // namespace

// sky=colour with the true sky colour: the absolute lights come back (the fixed
// colour fixes the white balance; mean_albedo fixes the scale) within 1e-3, with no
// warning. The paper's order on the same photo clamps the sky and fits it worse.
TEST(StrokeSolveSkyColour, GivenColourRecoversAYellowSky)
{
    const Truth truth = yellow_sky_truth();
    const Scene sc = make_scene(sphere(), truth, halves);
    dfx::StrokeSolveSettings o = settings_for(truth);
    o.sky = dfx::SkyColour::Given;
    o.sky_colour = { 3.0, 3.2, 1.0 }; // the truth's colour, at another scale
    dfx::StrokeSolveResult r;
    ASSERT_TRUE(dfx::stroke_solve(r, sc.photo, sc.proxy, sc.strokes, o)) << r.geterror();
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(r.E_sun[c], truth.E[c], 1e-3 * truth.E[c]) << c;
        EXPECT_NEAR(r.L_env[c], truth.L[c], 1e-3 * truth.L[c]) << c;
        EXPECT_NEAR(r.sky_colour[c], truth.L[c] / luminance(truth.L), 1e-12) << c;
    }
    EXPECT_TRUE(r.warnings().empty()) << r.warnings().front();
    EXPECT_TRUE(r.converged);
    std::vector<float> colour;
    ASSERT_TRUE(dfx::get_float_array(r.solve.spec(), "dfx:sky_colour", colour, 3));
    EXPECT_NEAR(colour[0], r.sky_colour[0], 1e-6);
    EXPECT_EQ(r.solve.spec().get_string_attribute("dfx:sky"), "colour");

    dfx::StrokeSolveSettings order = settings_for(truth);
    dfx::StrokeSolveResult ro;
    ASSERT_TRUE(dfx::stroke_solve(ro, sc.photo, sc.proxy, sc.strokes, order)) << ro.geterror();
    // The order cannot represent this sky: a bound binds and the fit is worse by two
    // orders of magnitude (measured: RMS 2.3e-3 against 2.5e-7).
    EXPECT_GT(ro.order_excess_variances, 0.0);
    EXPECT_GT(ro.residual_rms, 100.0 * r.residual_rms);
    std::printf("yellow sky: RMS residual %.3g with sky=colour, %.3g with the colour order\n",
        r.residual_rms, ro.residual_rms);
}

// sky=surroundings: the photo's background is the colour q of the meadow, and the sky
// that lit the sphere is μ·q. The panorama of the photo is q over the sphere but for
// the frame's middle, where the sphere itself is (about a tenth of the frame, the frame
// 3 % of the sphere's solid angle), so the solved colour is q's within 2 % (measured:
// 1.2 % in blue, the sphere's bluer half) and the lights within 2 %; without warning.
TEST(StrokeSolveSkyColour, SurroundingsGiveTheBackgroundsColour)
{
    Truth truth = yellow_sky_truth();
    const std::array<double, 3> q { 0.09, 0.096, 0.03 }; // radiance of the surroundings
    truth.background = q;
    for (int c = 0; c < 3; ++c)
        truth.L[c] = q[c]; // a sky of the surroundings' own radiance (μ = lum(q))
    const Scene sc = make_scene(sphere(), truth, halves);
    dfx::StrokeSolveSettings o = settings_for(truth);
    o.sky = dfx::SkyColour::Surroundings;
    dfx::StrokeSolveResult r;
    ASSERT_TRUE(dfx::stroke_solve(r, sc.photo, sc.proxy, sc.strokes, o)) << r.geterror();
    std::printf("sky=surroundings: colour (%.4f, %.4f, %.4f) vs the background's (%.4f, %.4f, "
                "%.4f); E_sun (%.4f, %.4f, %.4f), L_env (%.4f, %.4f, %.4f)\n",
        r.sky_colour[0], r.sky_colour[1], r.sky_colour[2], q[0] / luminance(q), q[1] / luminance(q),
        q[2] / luminance(q), r.E_sun[0], r.E_sun[1], r.E_sun[2], r.L_env[0], r.L_env[1],
        r.L_env[2]);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(r.sky_colour[c], q[c] / luminance(q), 0.02 * q[c] / luminance(q)) << c;
        EXPECT_NEAR(r.E_sun[c], truth.E[c], 0.02 * truth.E[c]) << c;
        EXPECT_NEAR(r.L_env[c], truth.L[c], 0.02 * truth.L[c]) << c;
    }
    EXPECT_TRUE(r.warnings().empty()) << r.warnings().front();
    EXPECT_EQ(r.solve.spec().get_string_attribute("dfx:sky"), "surroundings");
}

// A given sky colour that is not positive in every channel is refused by name.
TEST(StrokeSolveSkyColour, NonPositiveColourIsRefused)
{
    const Truth truth = yellow_sky_truth();
    const Scene sc = make_scene(sphere(), truth, halves);
    dfx::StrokeSolveSettings o = settings_for(truth);
    o.sky = dfx::SkyColour::Given;
    o.sky_colour = { 1.0, 0.5, 0.0 };
    dfx::StrokeSolveResult r;
    EXPECT_FALSE(dfx::stroke_solve(r, sc.photo, sc.proxy, sc.strokes, o));
    EXPECT_NE(r.geterror().find("sky=colour"), std::string::npos);
}
