// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve on a render from an independent renderer: Blender Cycles
// (scripts/blender/strokesolve_scene.py, run here headless; its output is never
// committed). A diffuse ground plane and a diffuse cylinder lying on it, a Sun lamp
// of strength S and colour c, a uniform world of radiance L, direct light only.
// Oracle (Cycles' units, the issue text): a sun of strength S on albedo ρ gives
// radiance ρ·S·cosθ/π and a uniform world gives ρ·L on an unoccluded surface, so
// with the plane's albedo as the gauge region the solve must return
// E_sun = S·c and L_env = L, and the cylinder's albedo.
// Tolerances: 3 % on E_sun and the cylinder albedo (Cycles' Monte Carlo noise at 64
// samples per pixel, ~1 % per pixel, and the pixel-area filter on the curved cylinder);
// 5 % on L_env, because the sky is only ~20 % of the red radiance of the strokes
// (ρL vs ρE·cosθ/π with E/L ≈ 17), so a 1 % radiance error becomes ~5 % on L_R.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebuf.h>

#include "dfx_test_util.h"
#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

struct CyclesScene {
    int width = 96, height = 72;
    double hfov = 40.0, pitch = -10.0;
    V3d sun = V3d(0.4, 0.8, 0.45).normalized();
    double sun_strength = 3.0;
    std::array<double, 3> sun_colour { 1.0, 0.9, 0.75 };
    std::array<double, 3> world { 0.18, 0.24, 0.34 };
    double plane_y = -1.0;
    std::array<double, 3> plane_albedo { 0.5, 0.5, 0.5 };
    std::array<double, 3> cyl_albedo { 0.6, 0.35, 0.2 };
    V3d cyl_centre { 0.0, -0.6, -4.0 };
    double cyl_radius = 0.4, cyl_half_length = 1.0;
};

std::string
csv(const std::array<double, 3>& v)
{
    char b[128];
    std::snprintf(b, sizeof(b), "%.9g,%.9g,%.9g", v[0], v[1], v[2]);
    return b;
}

std::string
csv(const V3d& v)
{
    return csv(std::array<double, 3> { v.x, v.y, v.z });
}

} // namespace

TEST(StrokeSolveCycles, RecoversSunAndSkyOfACyclesRender)
{
    DFX_REQUIRE_BLENDER(blender);
    const CyclesScene cs;
    dfx_test::TempDir tmp;
    const std::string exr = tmp.file("cycles.exr");
    const std::string script
        = std::string(DFX_SOURCE_DIR) + "/scripts/blender/strokesolve_scene.py";
    char sizes[256];
    std::snprintf(sizes, sizeof(sizes),
        " --width %d --height %d --hfov %.9g --pitch %.9g --samples 64"
        " --sun-strength %.9g --plane-y %.9g --cyl-radius %.9g --cyl-half-length %.9g",
        cs.width, cs.height, cs.hfov, cs.pitch, cs.sun_strength, cs.plane_y, cs.cyl_radius,
        cs.cyl_half_length);
    const std::string command = blender
        + " -b --factory-startup -noaudio --python-exit-code 1 --python " + script + " -- --out "
        + exr + sizes + " --sun " + csv(cs.sun) + " --sun-colour " + csv(cs.sun_colour)
        + " --world " + csv(cs.world) + " --plane-albedo " + csv(cs.plane_albedo) + " --cyl-albedo "
        + csv(cs.cyl_albedo) + " --cyl-centre " + csv(cs.cyl_centre);
    const auto result = dfx_test::run_command(command);
    ASSERT_EQ(result.exit_code, 0) << result.output;
    OIIO::ImageBuf render(exr);
    ASSERT_TRUE(render.read(0, 0, true, OIIO::TypeFloat)) << render.geterror();
    ASSERT_EQ(render.spec().width, cs.width);
    ASSERT_EQ(render.spec().height, cs.height);
    OIIO::ImageBuf photo = OIIO::ImageBufAlgo::channels(render, 3, {});

    // The same scene as analytic shapes: PROXY image and strokes.
    Shape ground;
    ground.kind = Shape::Plane;
    ground.centre = V3d(0, cs.plane_y, 0);
    ground.plane_normal = V3d(0, 1, 0);
    Shape cyl;
    cyl.kind = Shape::Cylinder;
    cyl.centre = cs.cyl_centre;
    cyl.radius = cs.cyl_radius;
    cyl.half_length = cs.cyl_half_length;
    const std::vector<Shape> shapes { ground, cyl };
    const dfx::Camera cam = dfx::make_camera(cs.width, cs.height, cs.hfov, nullptr, cs.pitch, 0);
    auto shape_at = [&](int x, int y) {
        V3d P, N;
        int id = -1;
        if (x < 0 || y < 0 || x >= cs.width || y >= cs.height)
            return -1;
        hit_nearest(shapes, cam.ray_direction(x + 0.5, y + 0.5), P, N, id);
        return id;
    };
    const Labeller labeller = [&](int x, int y, const V3d&, const V3d& P, int id) {
        // Interior pixels only (the render's pixel filter mixes shapes at edges).
        for (int d = -1; d <= 1; ++d)
            if (shape_at(x + d, y) != id || shape_at(x, y + d) != id)
                return 0;
        if (id == 1)
            return 2; // cylinder
        // Ground: away from the cylinder, whose body hides part of the sky, and not
        // in its sun shadow.
        const bool near_cylinder = std::abs(P.z - cs.cyl_centre.z) < 4 * cs.cyl_radius
            && std::abs(P.x) < cs.cyl_half_length + 4 * cs.cyl_radius;
        V3d Q, M;
        Shape moved = cyl;
        moved.centre = cyl.centre - P; // ray from P: shift the scene
        const bool shadowed = hit(moved, cs.sun, Q, M);
        return near_cylinder || shadowed ? 0 : 1;
    };
    Truth unused;
    Scene sc = make_scene(shapes, unused, labeller, 0.0, 1, cs.width, cs.height, cs.hfov, cs.pitch);
    int n_plane = 0, n_cyl = 0;
    for (int label : sc.label)
        n_plane += label == 1, n_cyl += label == 2;
    ASSERT_GT(n_plane, 200);
    ASSERT_GT(n_cyl, 200);

    dfx::StrokeSolveSettings o;
    o.sundir = cs.sun;
    o.Cmodel = dfx::SkyModel::Skydome; // the ground is black below the horizon
    o.gauge = dfx::GaugeMode::Region;
    o.gauge_label = 1;
    o.known_albedo = cs.plane_albedo;
    dfx::StrokeSolveResult r;
    ASSERT_TRUE(dfx::stroke_solve(r, photo, sc.proxy, sc.strokes, o)) << r.geterror();
    std::array<double, 3> cyl_mean {};
    for (size_t p = 0; p < r.albedo.size(); ++p)
        if (r.material[p] == 2)
            for (int c = 0; c < 3; ++c)
                cyl_mean[c] += r.albedo[p][c] / n_cyl;
    double worst_E = 0, worst_L = 0, worst_a = 0;
    for (int c = 0; c < 3; ++c) {
        const double E_true = cs.sun_strength * cs.sun_colour[c], L_true = cs.world[c];
        worst_E = std::max(worst_E, std::abs(r.E_sun[c] - E_true) / E_true);
        worst_L = std::max(worst_L, std::abs(r.L_env[c] - L_true) / L_true);
        worst_a = std::max(worst_a, std::abs(cyl_mean[c] - cs.cyl_albedo[c]) / cs.cyl_albedo[c]);
        EXPECT_NEAR(r.E_sun[c], E_true, 0.03 * E_true) << "E_sun channel " << c;
        EXPECT_NEAR(r.L_env[c], L_true, 0.05 * L_true) << "L_env channel " << c;
        EXPECT_NEAR(cyl_mean[c], cs.cyl_albedo[c], 0.03 * cs.cyl_albedo[c]) << "albedo " << c;
    }
    std::printf("Cycles: E_sun (%.4f %.4f %.4f) vs (%.4f %.4f %.4f), L_env (%.4f %.4f %.4f) vs "
                "(%.4f %.4f %.4f); max rel. error E %.2f%%, L %.2f%%, cylinder albedo %.2f%% "
                "(%d plane + %d cylinder stroke pixels, %d iterations)\n",
        r.E_sun[0], r.E_sun[1], r.E_sun[2], cs.sun_strength * cs.sun_colour[0],
        cs.sun_strength * cs.sun_colour[1], cs.sun_strength * cs.sun_colour[2], r.L_env[0],
        r.L_env[1], r.L_env[2], cs.world[0], cs.world[1], cs.world[2], 100 * worst_E, 100 * worst_L,
        100 * worst_a, n_plane, n_cyl, r.iterations);

    // sun=auto on the same render: plane + cylinder normals span two planes of
    // directions, so the sun is identifiable; report and bound the error (5°, the
    // issue's noisy bound; Cycles' noise is of that order).
    dfx::StrokeSolveSettings a = o;
    a.sun = dfx::SunMode::Auto;
    a.sundir.reset();
    dfx::StrokeSolveResult ra;
    ASSERT_TRUE(dfx::stroke_solve(ra, photo, sc.proxy, sc.strokes, a)) << ra.geterror();
    const double err = std::acos(std::clamp(ra.sundir.dot(cs.sun), -1.0, 1.0)) * 180.0 / k_pi;
    std::printf("Cycles sun=auto: error %.3f deg, reported 95%% uncertainty %.3f deg\n", err,
        ra.sun_uncertainty_degrees);
    EXPECT_LE(err, 5.0);
}
