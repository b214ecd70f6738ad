// SPDX-License-Identifier: Apache-2.0
// sun=auto: the sun direction minimising the eq. 2 residual. Oracle: the sun
// direction that made the synthetic eq. 1 photo (diffuse, k = 0, so eq. 2 is exact).
#include <cmath>

#include <gtest/gtest.h>

#include "stroke_solve.h"
#include "sun_search.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

int
halves(int, int, const V3d&, const V3d& P)
{
    return P.x < 0 ? 1 : 2;
}

double
angle_degrees(const V3d& a, const V3d& b)
{
    return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / k_pi;
}

struct AutoRun {
    bool ok;
    std::string error;
    dfx::StrokeSolveResult r;
};

AutoRun
solve_auto(const Scene& sc)
{
    dfx::StrokeSolveSettings o;
    o.sun = dfx::SunMode::Auto;
    AutoRun out;
    out.ok = dfx::stroke_solve(out.r, sc.photo, sc.proxy, sc.strokes, o);
    out.error = out.r.geterror();
    return out;
}

} // namespace

// Several sun directions (front-lit, side-lit, low and high), noise-free: ≤ 2°.
TEST(StrokeSolveSunAuto, NoiseFreeWithinTwoDegrees)
{
    const V3d suns[]
        = { V3d(0.5, 0.7, 0.5), V3d(-0.6, 0.5, 0.3), V3d(0.2, 0.25, 0.9), V3d(0.1, 0.95, -0.2) };
    for (const V3d& sun : suns) {
        Truth truth;
        truth.sundir = sun.normalized();
        const Scene sc = make_scene(sphere(), truth, halves);
        const AutoRun a = solve_auto(sc);
        ASSERT_TRUE(a.ok) << a.error;
        const double err = angle_degrees(a.r.sundir, truth.sundir);
        std::printf("sun=auto noise-free: error %.4f deg, reported uncertainty %.3f deg\n", err,
            a.r.sun_uncertainty_degrees);
        EXPECT_TRUE(a.r.sun_estimated);
        EXPECT_LE(err, 2.0);
    }
}

// 1 % multiplicative Gaussian noise: ≤ 5°, and the truth lies inside the reported
// uncertainty radius (with a 1° allowance for the local quadratic model).
TEST(StrokeSolveSunAuto, OnePercentNoiseWithinFiveDegrees)
{
    const V3d suns[] = { V3d(0.5, 0.7, 0.5), V3d(-0.6, 0.5, 0.3) };
    unsigned seed = 11;
    for (const V3d& sun : suns) {
        Truth truth;
        truth.sundir = sun.normalized();
        const Scene sc = make_scene(sphere(), truth, halves, 0.01, seed++);
        const AutoRun a = solve_auto(sc);
        ASSERT_TRUE(a.ok) << a.error;
        const double err = angle_degrees(a.r.sundir, truth.sundir);
        std::printf("sun=auto 1%% noise: error %.3f deg, reported 95%% uncertainty %.3f deg\n", err,
            a.r.sun_uncertainty_degrees);
        EXPECT_LE(err, 5.0);
        EXPECT_GT(a.r.sun_uncertainty_degrees, 0.0);
        EXPECT_LE(err, a.r.sun_uncertainty_degrees + 1.0);
    }
}

// The residual is (near) zero at the true sun and larger away from it (eq. 2 exact).
TEST(StrokeSolveSunAuto, ResidualMinimalAtTruth)
{
    Truth truth;
    const Scene sc = make_scene(sphere(), truth, halves);
    // Gather the stroke pixels as the solver sees them.
    std::vector<V3d> normal;
    std::vector<double> visible, sky;
    std::vector<std::array<double, 3>> photo;
    std::vector<int> material;
    std::vector<float> px(size_t(sc.width) * sc.height * 3);
    sc.photo.get_pixels(sc.photo.roi(), OIIO::TypeFloat, px.data());
    for (size_t i = 0; i < sc.label.size(); ++i)
        if (sc.label[i] > 0) {
            normal.push_back(sc.normal[i]);
            visible.push_back(1.0);
            sky.push_back(k_pi);
            photo.push_back({ px[i * 3], px[i * 3 + 1], px[i * 3 + 2] });
            material.push_back(sc.label[i] - 1);
        }
    dfx::SunSearchInput in;
    in.normal = &normal;
    in.sun_visible = &visible;
    in.sky = &sky;
    in.photo = &photo;
    in.material = &material;
    in.nmaterials = 2;
    double sum_ii = 0;
    for (auto& p : photo)
        for (double v : p)
            sum_ii += v * v;
    const double at_truth = dfx::sun_residual(in, truth.sundir);
    EXPECT_LE(at_truth, 1e-10 * sum_ii); // float photo rounding only
    const double off = dfx::sun_residual(in, V3d(0.4, 0.75, 0.52).normalized());
    EXPECT_GT(off, 100 * at_truth + 1e-12);
    // The search's normal-binned sums give the same R(l) as the pixel-by-pixel sum
    // (oracle) for directions all over the hemisphere, terminator cells included;
    // 1e-9 relative: only the order of the double sums differs.
    double worst = 0;
    for (int i = 0; i < 200; ++i) {
        const double y = (i + 0.5) / 200, r = std::sqrt(1 - y * y), phi = 2.39996323 * i;
        const V3d l(r * std::cos(phi), y, r * std::sin(phi));
        const double direct = dfx::sun_residual(in, l), binned = dfx::sun_residual_binned(in, l);
        worst = std::max(worst, std::abs(binned - direct) / std::max(direct, 1e-300));
    }
    EXPECT_LE(worst, 1e-9);
}

// A cylinder's normals span one plane: the sun's component along the axis is not
// identifiable, which the uncertainty must show (warning, radius > 10°).
TEST(StrokeSolveSunAuto, CylinderIsReportedUncertain)
{
    Shape cyl;
    cyl.kind = Shape::Cylinder;
    cyl.centre = V3d(0, 0, -5);
    cyl.radius = 0.8;
    cyl.half_length = 1.4;
    Truth truth;
    const Scene sc = make_scene(cyl, truth, halves);
    const AutoRun a = solve_auto(sc);
    ASSERT_TRUE(a.ok) << a.error;
    EXPECT_GT(a.r.sun_uncertainty_degrees, 10.0);
    bool warned = false;
    for (auto& w : a.r.warnings())
        warned = warned || w.find("poorly constrained") != std::string::npos;
    EXPECT_TRUE(warned);
}

// A flat proxy under the strokes: no direction can be told from another → clear error.
TEST(StrokeSolveSunAuto, FlatStrokesFail)
{
    Shape plane;
    plane.kind = Shape::Plane;
    plane.centre = V3d(0, 0, -5);
    plane.plane_normal = V3d(0, 0, 1);
    Truth truth;
    const Scene sc = make_scene(plane, truth, halves);
    const AutoRun a = solve_auto(sc);
    EXPECT_FALSE(a.ok);
    EXPECT_NE(a.error.find("do not vary"), std::string::npos) << a.error;
}
