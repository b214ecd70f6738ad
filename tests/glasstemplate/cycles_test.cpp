// SPDX-License-Identifier: Apache-2.0
// The pane renderer against Blender Cycles (an independent path tracer): one
// spherical-cap water droplet on the glass over a textured background plane,
// rendered by tests/glasstemplate/cycles_pane_scene.py headless and by
// glass::render_pane. Cycles' output is never stored: it is rendered here.
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

#include <OpenImageIO/imagebufalgo.h>

#include "dfx_test_util.h"
#include "pane_render.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {
constexpr double k_pi = 3.14159265358979323846;
}

// Oracle: Cycles (Glass BSDF, IOR 1.333, full multi-bounce paths, 128 spp,
// box filter 1 px). Compared where both models should agree:
//  - off the droplet (> 2 px outside the contact circle), the background as
//    seen directly: Cycles box-filters a bilinear texture, we take the pixel,
//    so a pixel beside a checker step Δ = 0.3 differs by Δ/8; 2 of every 10
//    columns and rows are beside a step: mean |Δ| ≈ 0.4·0.3/8 = 0.015 at most
//    (measured 0.012), everything else agrees;
//  - on the droplet's inner 70 % radius (away from the rim, where our single-
//    scattering model and Cycles' internal bounces differ most): mean |Δ| over
//    the region ≤ 4 % of the mean radiance — the budget is the internal light
//    we replace by the room (R₂·L_bg ≤ 3 % for these angles) plus Cycles noise
//    (σ ≈ L·√(R₁/128) ≈ 1.3 % per pixel, averaged over ~300 pixels).
// Measured: 0.7 %. A wrong refraction shows: rendering ours with ior 1.0
// gives 33 %, with ior 1.5 25 % (checked by hand once).
TEST(PaneRenderCycles, OneDropletMatchesCycles)
{
    DFX_REQUIRE_BLENDER(blender);
    dfx_test::TempDir tmp;
    const int W = 80, H = 60;
    const double hfov = 40, glass = 0.5, behind = 1.0, room = 0.02;
    const double cu = 50, cv = 26, R = 18, cap = 7;
    // The background: a four-corner gradient plus a checker (oiiotool, linear float).
    const std::string bg_path = tmp.file("bg.exr");
    const auto made = dfx_test::run_command(
        "oiiotool --pattern fill:topleft=0.1,0.2,0.6:topright=0.8,0.3,0.2:bottomleft=0.2,0.7,0.1:"
        "bottomright=0.9,0.9,0.3 80x60 3 --pattern checker:width=10:height=10:color1=0.3,0.3,0.3:"
        "color2=0,0,0 80x60 3 --add -d float -o "
        + bg_path);
    ASSERT_EQ(made.exit_code, 0) << made.output;
    const std::string out = tmp.file("cycles.exr");
    char args[512];
    std::snprintf(args, sizeof(args),
        " -- --out %s --background %s --res %dx%d --hfov %g --glass %g --behind %g"
        " --cap-centre %g,%g --cap-radius %g --cap-height %g --room %g --spp 128",
        out.c_str(), bg_path.c_str(), W, H, hfov, glass, behind, cu, cv, R, cap, room);
    const std::string script
        = std::string(DFX_SOURCE_DIR) + "/tests/glasstemplate/cycles_pane_scene.py";
    const auto rendered = dfx_test::run_command(
        blender + " -b --factory-startup -noaudio --python-exit-code 1 --python " + script + args);
    ASSERT_EQ(rendered.exit_code, 0) << rendered.output;
    ImageBuf cycles(out);
    ASSERT_TRUE(cycles.read(0, 0, true, OIIO::TypeFloat)) << cycles.geterror();
    ImageBuf background(bg_path);
    ASSERT_TRUE(background.read(0, 0, true, OIIO::TypeFloat));

    // Ours: the same cap sampled on the pixel grid of the glass.
    ImageBuf height(ImageSpec(W, H, 1, OIIO::TypeFloat));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const double rho2 = (x + 0.5 - cu) * (x + 0.5 - cu) + (y + 0.5 - cv) * (y + 0.5 - cv);
            const float h
                = float(std::max(0.0, std::sqrt(std::max(0.0, R * R - rho2)) - (R - cap)));
            height.setpixel(x, y, &h, 1);
        }
    dfx::glass::PaneScene scene;
    scene.focal_pixels = 0.5 * W / std::tan(0.5 * hfov * k_pi / 180);
    scene.glass_distance = glass;
    scene.background_distance = behind;
    scene.key_radiance = Imath::V3f(0.0f);
    scene.room_radiance = Imath::V3f(float(room));
    scene.samples_per_axis = 4;
    ImageBuf ours, coverage;
    ASSERT_TRUE(
        dfx::glass::render_pane(ours, coverage, height, background, background, scene, {}, 2));

    if (const char* dump = std::getenv("DFX_GLASS_DUMP")) {
        ours.write(std::string(dump) + "/ours.exr");
        cycles.write(std::string(dump) + "/cycles.exr");
    }
    const double a = std::sqrt(R * R - (R - cap) * (R - cap)); // contact radius, px
    double outside_sum = 0, inside_sum = 0, inside_ref = 0;
    int outside_n = 0, inside_n = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const double rho = std::hypot(x + 0.5 - cu, y + 0.5 - cv);
            float o[3], c[4];
            ours.getpixel(x, y, o, 3);
            cycles.getpixel(x, y, c, 4);
            double diff = 0, ref = 0;
            for (int k = 0; k < 3; ++k) {
                diff += std::abs(o[k] - c[k]) / 3;
                ref += c[k] / 3;
            }
            if (rho > a + 2) {
                outside_sum += diff;
                ++outside_n;
            } else if (rho < 0.7 * a) {
                inside_sum += diff;
                inside_ref += ref;
                ++inside_n;
            }
        }
    ASSERT_GT(inside_n, 250);
    const double outside_mean = outside_sum / outside_n, inside_rel = inside_sum / inside_ref;
    std::printf("Cycles vs pane_render: off-droplet mean |diff| %.4f, droplet interior %.2f %% of "
                "the mean\n",
        outside_mean, 100 * inside_rel);
    EXPECT_LE(outside_mean, 0.015);
    EXPECT_LE(inside_rel, 0.04);
}
