// SPDX-License-Identifier: Apache-2.0
// The pane renderer against closed forms: a flat water slab (parallel faces:
// lateral shift only), a spherical cap (ray–sphere intersection, Snell's law by
// hand). The Fresnel and Snell formulas themselves: tests/core/optics_test.cpp.
#include <cmath>

#include <gtest/gtest.h>

#include <dfx/constants.h>

#include "pane_render.h"

using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ImageSpec;

using dfx::k_pi;

namespace {

ImageBuf
height_image(int w, int h, const std::function<float(double, double)>& f)
{
    ImageBuf buf(ImageSpec(w, h, 1, OIIO::TypeFloat));
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const float v = f(x + 0.5, y + 0.5);
            buf.setpixel(x, y, &v, 1);
        }
    return buf;
}

/// Snell's law written with angles, independent of pane_render's vector form.
V3d
snell(const V3d& d, const V3d& n, double eta)
{
    const double cos_i = -d.dot(n);
    const double theta_t = std::asin(eta * std::sqrt(1 - cos_i * cos_i));
    const V3d tangent = (d + cos_i * n).normalized(); // in-plane direction along the surface
    return (std::sin(theta_t) * tangent - std::cos(theta_t) * n).normalized();
}

} // namespace

// Oracle: a water slab of constant thickness η0 has parallel faces, so the ray
// leaves along its own direction, shifted towards the optical axis by
// η0·(tan θ_air − tan θ_water) on the glass; seen on the background plane
// at Z_b that is a shift of that amount × f/Z_b pixels. Tolerance 1e-6 px:
// bisection to 2⁻³⁰ of the height bound, double precision.
TEST(PaneRender, FlatSlabShiftsTheBackgroundByTheClosedForm)
{
    const int w = 64, h = 48;
    const double eta0 = 3.0;
    const ImageBuf slab = height_image(w, h, [&](double, double) { return float(eta0); });
    dfx::glass::PaneScene scene;
    scene.focal_pixels = 80;
    scene.glass_distance = 0.5;
    scene.background_distance = 2.0;
    const double f = scene.focal_pixels, z_b = f * (0.5 + 2.0) / 0.5;
    for (auto [px, py] :
        { std::pair { 32.0, 24.0 }, { 50.3, 10.7 }, { 3.2, 40.1 }, { 60.0, 2.0 } }) {
        const dfx::glass::PaneSample s
            = dfx::glass::trace_pane_sample(slab, float(eta0), scene, px, py);
        ASSERT_TRUE(s.hit);
        EXPECT_NEAR(s.height, eta0, 1e-6);
        const double qx = px - 32, qy = py - 24, rho = std::hypot(qx, qy);
        const double tan_air = rho / f;
        const double sin_w = std::sin(std::atan(tan_air)) / scene.ior;
        const double tan_water = sin_w / std::sqrt(1 - sin_w * sin_w);
        const double shift = eta0 * (tan_air - tan_water) * f / z_b; // pixels, towards the axis
        const double ex = rho > 0 ? px - shift * qx / rho : px,
                     ey = rho > 0 ? py - shift * qy / rho : py;
        EXPECT_NEAR(s.background_uv.x, ex, 1e-6) << px << "," << py;
        EXPECT_NEAR(s.background_uv.y, ey, 1e-6) << px << "," << py;
        EXPECT_LT(s.reflectance_out, 1.0);
    }
}

// Oracle: a spherical cap (radius R = 40 px, height 10 px, centred on the
// optical axis) sampled on the pixel grid, against the exact ray–sphere
// intersection and Snell's law in angle form. Tolerances from the grid:
// bilinear interpolation errs by ≤ (Δ²/8)(|h_uu| + |h_vv|) ≈ (1/4)(1/R)(1+s²)^{3/2}
// ≤ 0.008 px in height for slopes s ≤ 0.45 (Δ = 1 px); central-difference slopes err
// by O(Δ²·h''') ≈ 1e-3, allowed 5e-3 per component; the refracted ray then
// turns by ≤ 5e-3·(1 − 1/n) rad, which moves the background point by
// ≤ 1.25e-3·(Z_b − f)·f/Z_b = 0.125 px (measured: ≤ 0.007 px).
TEST(PaneRender, SphericalCapMatchesRaySphereIntersection)
{
    const int w = 96, h = 96;
    const double R = 40, cap = 10, cx = 48, cy = 48;
    const ImageBuf bump = height_image(w, h, [&](double u, double v) {
        const double rho2 = (u - cx) * (u - cx) + (v - cy) * (v - cy);
        return float(std::max(0.0, std::sqrt(std::max(0.0, R * R - rho2)) - (R - cap)));
    });
    dfx::glass::PaneScene scene;
    scene.focal_pixels = 200;
    scene.glass_distance = 0.5;
    scene.background_distance = 0.5;
    const double f = scene.focal_pixels, z_b = f * 2.0;
    const V3d centre(0, 0, -f - (R - cap)); // sphere centre, pixel units, camera space
    for (auto [px, py] :
        { std::pair { 48.0, 48.0 }, { 55.5, 44.2 }, { 40.0, 60.0 }, { 62.0, 50.0 } }) {
        const dfx::glass::PaneSample s
            = dfx::glass::trace_pane_sample(bump, float(cap), scene, px, py);
        ASSERT_TRUE(s.hit) << px << "," << py;
        // Exact: ray o = 0, d through (px, py); nearest root of |t d − C| = R.
        const V3d d = V3d(px - cx, -(py - cy), -f).normalized();
        const double b = d.dot(centre), c = centre.dot(centre) - R * R;
        const double t = b - std::sqrt(b * b - c);
        const V3d p = d * t, n = (p - centre).normalized();
        EXPECT_NEAR(s.height, p.z + f, 0.008) << px << "," << py;
        EXPECT_NEAR(s.normal.x, n.x, 5e-3);
        EXPECT_NEAR(s.normal.y, n.y, 5e-3);
        // Through the cap, down to the glass, out into air, onto the background.
        const V3d t1 = snell(d, n, 1 / scene.ior);
        const V3d base = p + t1 * ((p.z + f) / -t1.z);
        const V3d t2 = snell(t1, V3d(0, 0, 1), scene.ior);
        const V3d bg = base + t2 * ((z_b - f) / -t2.z);
        EXPECT_NEAR(s.background_uv.x, cx + f * bg.x / -bg.z, 0.15) << px << "," << py;
        EXPECT_NEAR(s.background_uv.y, cy - f * bg.y / -bg.z, 0.15) << px << "," << py;
    }
}
