// SPDX-License-Identifier: Apache-2.0
// DropletRender oracles (issues 5 and 10) on scenes built in code:
//  - a water sphere in front of a panorama vs an analytic per-pixel reference
//    (exact ray–sphere refraction/reflection, Fresnel, internal bounces);
//  - no droplets ⇒ outputs and composite == photo, bit for bit;
//  - I_naug reproduces a photo made with the shading model of docs (< 1 %);
//  - outside the traced footprint I_aug == I_naug bit for bit;
//  - energy: sun power into a droplet = deposited on the proxy + escaped (2 %),
//    and under a cap with bounces = absorbed + escaped + lost, per photon;
//  - a flat water layer on a diffuse floor under a uniform sky and under the
//    sun vs its closed form (Fresnel, total internal reflection trapping the
//    floor's light, radiance / n²), within 1 %;
//  - a white furnace (albedo 1, uniform sky) with a droplet stays uniform;
//  - the sky blocked by a sphere vs its form factor;
//  - sun glints: energy stable across seeds, no firefly a converged render
//    does not have;
//  - bit-identical results for 1 and 2 threads;
//  - bad input: NaN/Inf/negative panorama, droplets outside the image or off
//    the proxy, overlapping droplets, zero samples, an empty scene.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include <Imath/ImathBox.h>

#include <OpenImageIO/imagebufalgo.h>

#include "differential_composite.h"
#include "droplet_render.h"
#include "render_scenes.h"
#include <dfx/optics.h>

using namespace dfx;
using namespace dfx::testing;
using Imath::V3f;
using OIIO::ImageBuf;

namespace {

std::vector<float>
pixels(const ImageBuf& b)
{
    std::vector<float> v(size_t(b.spec().width) * b.spec().height * b.spec().nchannels);
    b.get_pixels(b.roi(), OIIO::TypeFloat, v.data());
    return v;
}

ImageBuf
constant_photo(const TestCamera& tc, float value)
{
    ImageBuf photo(OIIO::ImageSpec(tc.width, tc.height, 3, OIIO::TypeFloat));
    const float v[3] = { value, value * 0.9f, value * 0.8f };
    OIIO::ImageBufAlgo::fill(photo, v);
    return photo;
}

// Set DFX_RENDER_DUMP=dir to look at the test scenes (not used by assertions).
void
dump(const ImageBuf& b, const std::string& name)
{
    if (const char* dir = std::getenv("DFX_RENDER_DUMP"))
        b.write(std::string(dir) + "/" + name + ".exr");
}

bool
any_warning_contains(const DropletRenderResult& r, const std::string& text)
{
    for (const auto& w : r.warnings())
        if (w.find(text) != std::string::npos)
            return true;
    return false;
}

// Smooth analytic sky used by the sphere oracle (all channels > 0).
V3f
sky(const V3f& d)
{
    return V3f(0.6f + 0.5f * d.x, 0.6f + 0.5f * d.y + 0.15f * d.x * d.z, 0.6f + 0.5f * d.z);
}

// --- The independent analytic reference: exact ray–sphere optics ---------------
// What an escaping ray sees: `sky` by default.
using Background = std::function<V3f(const V3f&)>;

V3f
reference_sphere_radiance(const V3f& org, const V3f& dir, const V3f& centre, float radius,
    float ior, int depth, float weight, const Background& background = sky)
{
    // Ray–sphere intersection, nearest t > ε.
    const V3f oc = org - centre;
    const double b = double(oc.dot(dir)), c = double(oc.dot(oc)) - double(radius) * radius;
    const double disc = b * b - c;
    double t = -1;
    if (disc > 0) {
        const double s = std::sqrt(disc);
        if (-b - s > 1e-7)
            t = -b - s;
        else if (-b + s > 1e-7)
            t = -b + s;
    }
    if (t < 0 || depth > 12)
        return background(dir);
    const V3f p = org + float(t) * dir;
    V3f n = (p - centre) / radius;
    const bool entering = dir.dot(n) < 0;
    if (!entering)
        n = -n;
    const float eta_i = entering ? 1.0f : ior, eta_t = entering ? ior : 1.0f;
    const float R = fresnel_dielectric(-dir.dot(n), eta_i, eta_t);
    V3f out(0);
    if (weight * R > 1e-5f)
        out += R
            * reference_sphere_radiance(p + 1e-6f * n, reflect(dir, n), centre, radius, ior,
                depth + 1, weight * R, background);
    V3f t_dir;
    if (R < 1 && weight * (1 - R) > 1e-5f && refract(dir, n, eta_i / eta_t, t_dir))
        out += (1 - R)
            * reference_sphere_radiance(
                p - 1e-6f * n, t_dir, centre, radius, ior, depth + 1, weight * (1 - R), background);
    return out;
}

// The photo of the analytic sky: each pixel the mean of 8×8 rays through it,
// so that the photo and the panorama agree where the frame shows the sky.
ImageBuf
sky_photo(const TestCamera& tc)
{
    ImageBuf photo(OIIO::ImageSpec(tc.width, tc.height, 3, OIIO::TypeFloat));
    const Camera cam = tc.camera();
    for (int y = 0; y < tc.height; ++y)
        for (int x = 0; x < tc.width; ++x) {
            V3f acc(0);
            for (int j = 0; j < 8; ++j)
                for (int i = 0; i < 8; ++i) {
                    const Imath::V3d d = cam.ray_direction(x + (i + 0.5) / 8, y + (j + 0.5) / 8);
                    acc += sky(V3f(float(d.x), float(d.y), float(d.z)));
                }
            acc /= 64.0f;
            photo.setpixel(x, y, &acc.x, 3);
        }
    return photo;
}

struct SphereScene {
    TestCamera tc;
    ImageBuf photo, proxy, solve, env;
    MeshList drops;
    V3f centre { 0.0f, 0.0f, -0.5f };
    float radius = 0.12f;
    SphereScene()
    {
        tc.width = 64, tc.height = 48, tc.hfov = 40;
        photo = sky_photo(tc);
        proxy = make_plane_proxy(tc, V3f(0, 0, -5), V3f(0, 0, 1), /*covered=*/false);
        solve = make_solve(
            tc, [](int, int) { return V3f(0); }, V3f(0), V3f(0, 1, 0));
        env = make_panorama(1024, 512, sky);
        drops.push_back(make_sphere(centre, radius, 96, 192));
    }
};

// Mean relative error of I_aug over the fully covered sphere pixels against
// the analytic reference with `background`, 4×4 rays per pixel.
double
sphere_error(const SphereScene& sc, const DropletRenderResult& r, const Background& background)
{
    const Camera cam = sc.tc.camera();
    const auto aug = pixels(r.I_aug), M = pixels(r.M);
    double err = 0, ref_sum = 0;
    int count = 0;
    for (int y = 0; y < sc.tc.height; ++y)
        for (int x = 0; x < sc.tc.width; ++x) {
            const size_t i = size_t(y) * sc.tc.width + x;
            if (M[i] < 1.0f)
                continue; // sphere pixels only (fully covered)
            V3f ref(0);
            const int n = 4;
            for (int sy = 0; sy < n; ++sy)
                for (int sx = 0; sx < n; ++sx) {
                    const Imath::V3d d = cam.ray_direction(x + (sx + 0.5) / n, y + (sy + 0.5) / n);
                    ref += reference_sphere_radiance(V3f(0), V3f(d.x, d.y, d.z), sc.centre,
                        sc.radius, 1.333f, 0, 1.0f, background);
                }
            ref /= float(n * n);
            for (int c = 0; c < 3; ++c) {
                err += std::fabs(aug[3 * i + c] - ref[c]);
                ref_sum += ref[c];
            }
            ++count;
        }
    EXPECT_GT(count, 200); // the sphere covers a good part of the image
    return count > 0 ? err / ref_sum : 1.0;
}

} // namespace

TEST(DropletRender, WaterSphereMatchesAnalyticReference)
{
    // Oracle: exact ray–sphere optics evaluated per sample in this test
    // (reference_sphere_radiance, analytic sky). The renderer sees a
    // 96×192 UV-sphere mesh and a 1024×512 bilinear lat-long map of the same
    // sky, hence the 1 % mean tolerance of issue 5 (tessellation of the
    // silhouette and texel interpolation are well below it). The photo is
    // that sky seen by the camera, so the rays that leave the sphere into the
    // frame (the backplate, on by default) see it too.
    SphereScene sc;
    DropletRenderSettings s;
    s.spp = 4;
    s.caustics = false;
    s.env_occlusion = false;
    s.sun_glints = false;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s))
        << r.geterror(false);
    const double mean_relative = sphere_error(sc, r, sky);
    std::printf("water sphere: mean relative error %.4f %%\n", 100 * mean_relative);
    EXPECT_LT(mean_relative, 0.01);
}

TEST(DropletRender, BackplateShowsThePhotoInsideTheFrame)
{
    // Oracle: the same exact sphere optics, where a ray that leaves the sphere
    // in a direction inside the frame sees the photo (here a constant green
    // unlike the sky) with the weight README "Backplate" gives, fading to the
    // sky over the frame's border, and the sky elsewhere.
    SphereScene sc;
    const V3f green(0.25f, 0.6f, 0.1f);
    OIIO::ImageBufAlgo::fill(sc.photo, { green.x, green.y, green.z });
    const Camera cam = sc.tc.camera();
    const Background seen = [&](const V3f& d) {
        double px = 0, py = 0;
        if (!cam.project(Imath::V3d(d.x, d.y, d.z), px, py))
            return sky(d);
        const double edge = std::min({ px, py, sc.tc.width - px, sc.tc.height - py });
        if (!(edge > 0))
            return sky(d);
        const float w = float(std::min(1.0, edge / (0.04 * std::min(sc.tc.width, sc.tc.height))));
        return w * green + (1.0f - w) * sky(d);
    };
    DropletRenderSettings s;
    s.spp = 4;
    s.caustics = false;
    s.env_occlusion = false;
    s.sun_glints = false;
    for (bool backplate : { true, false }) {
        s.backplate = backplate;
        DropletRenderResult r;
        ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s))
            << r.geterror(false);
        const double with = sphere_error(sc, r, seen), without = sphere_error(sc, r, sky);
        std::printf("backplate=%d: error vs the backplate reference %.4f %%, vs the sky-only "
                    "reference %.4f %%\n",
            int(backplate), 100 * with, 100 * without);
        // Each setting matches its own reference and not the other's.
        EXPECT_LT(backplate ? with : without, 0.01);
        EXPECT_GT(backplate ? without : with, 0.05);
    }
}

TEST(DropletRender, NoDropletsIsThePhotoBitExactly)
{
    SphereScene sc;
    DropletRenderSettings s;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, {}, s))
        << r.geterror(false);
    EXPECT_TRUE(r.identity);
    const auto photo = pixels(sc.photo), aug = pixels(r.I_aug), naug = pixels(r.I_naug);
    EXPECT_EQ(0, std::memcmp(photo.data(), aug.data(), photo.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(photo.data(), naug.data(), photo.size() * sizeof(float)));
    ImageBuf final_image = differential_composite(sc.photo, r.I_aug, r.I_naug, r.M);
    const auto fin = pixels(final_image);
    EXPECT_EQ(0, std::memcmp(photo.data(), fin.data(), photo.size() * sizeof(float)));

    // The operator pushes the photo Item itself (shared image), M = 0.
    DropletRenderOp op;
    OpContext ctx;
    std::vector<Item> in = { Item::colour(sc.photo, "lin_rec709"), Item::data(sc.proxy),
        Item::data(sc.solve), Item::colour(sc.env, "lin_rec709") },
                      out;
    ASSERT_TRUE(op.run(ctx, in, Params(&op.decl()), out)) << ctx.error;
    ASSERT_EQ(out.size(), 4u);
    EXPECT_EQ(out[0].image, in[0].image);
    EXPECT_EQ(out[1].image, in[0].image);
    EXPECT_EQ(out[2].image, in[0].image);
}

namespace {

// A leaf-like plane seen from above at 35° pitch, sun from the upper left.
struct PlaneScene {
    TestCamera tc;
    V3f sundir = V3f(-0.6f, 0.7f, 0.3f).normalized();
    V3f esun { 3.0f, 2.8f, 2.5f };
    V3f sky_radiance { 0.20f, 0.25f, 0.35f };
    float plane_y = -0.25f;
    ImageBuf photo, proxy, solve, env;
    std::function<V3f(int, int)> albedo = [](int x, int y) {
        return V3f(0.2f + 0.3f * float((x / 6 + y / 6) % 2), 0.45f, 0.15f + 0.002f * x);
    };
    PlaneScene(int w = 96, int h = 72)
    {
        tc.width = w, tc.height = h, tc.hfov = 40, tc.pitch = -35;
        proxy = make_plane_proxy(tc, V3f(0, plane_y, 0), V3f(0, 1, 0));
        solve = make_solve(tc, albedo, esun, sundir, sky_radiance);
        const V3f L = sky_radiance;
        env = make_panorama(256, 128, [L](const V3f&) { return L; });
        // The photo from the shading model of docs/design.md §1 with C_p = π (uniform sky), k = 0.
        photo.reset(OIIO::ImageSpec(w, h, 3, OIIO::TypeFloat));
        const float ndotl = std::max(0.0f, sundir.y);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const V3f a = albedo(x, y);
                float px[3];
                for (int c = 0; c < 3; ++c)
                    px[c] = a[c] / float(k_pi) * (esun[c] * ndotl + float(k_pi) * L[c]);
                photo.setpixel(x, y, px, 3);
            }
    }
    Camera camera() const { return tc.camera(); }
    /// World point on the plane seen at pixel (x, y).
    V3f plane_point(double x, double y) const
    {
        const Imath::V3d d = camera().ray_direction(x, y);
        const double t = plane_y / d.y;
        return V3f(float(t * d.x), float(plane_y), float(t * d.z));
    }
};

} // namespace

TEST(DropletRender, NaugReproducesThePhotoWithinOnePercent)
{
    // Oracle: the photo is computed in this test from the shading model of docs/design.md §1
    // (uniform sky L, C_p = π) with the true albedo; the renderer gets the
    // albedo texture, E_sun, the sun direction and a constant panorama whose
    // SH irradiance it projects itself (π·L up to the 6-digit SH constants,
    // docs/design.md §3: 1e-4 relative).
    PlaneScene sc;
    const V3f c = sc.plane_point(48, 36);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.01f, 70.0f) };
    DropletRenderSettings s;
    s.spp = 4;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    EXPECT_FALSE(r.passes.initialized()) << "the passes are built only when asked for";
    const auto photo = pixels(sc.photo), naug = pixels(r.I_naug);
    double max_rel = 0;
    for (size_t i = 0; i < photo.size(); ++i)
        max_rel = std::max(max_rel, std::fabs(double(naug[i]) - photo[i]) / photo[i]);
    std::printf("I_naug vs photo: max relative difference %.3g\n", max_rel);
    EXPECT_LT(max_rel, 0.01);
    EXPECT_LT(r.stats.naug_mean_relative_error, 0.01);
    // sky=sh: the panorama's SH irradiance, projected by the renderer itself
    // (constant map: E = π·L to the SH constants' 1e-4, docs/design.md §3).
    s.sky = RenderSky::Sh;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    const auto naug_sh = pixels(r.I_naug);
    max_rel = 0;
    for (size_t i = 0; i < photo.size(); ++i)
        max_rel = std::max(max_rel, std::fabs(double(naug_sh[i]) - photo[i]) / photo[i]);
    std::printf("I_naug (sky=sh) vs photo: max relative difference %.3g\n", max_rel);
    EXPECT_LT(max_rel, 0.01);
}

TEST(DropletRender, OutsideTheFootprintAugEqualsNaugAndCompositeIsThePhoto)
{
    PlaneScene sc(
        std::getenv("DFX_RENDER_BIG") ? 384 : 160, std::getenv("DFX_RENDER_BIG") ? 288 : 120);
    const V3f c = sc.plane_point(sc.tc.width / 2, sc.tc.height / 2);
    // A resting cap and a ball of water above the leaf (a hanging droplet's
    // lens: back focal length ≈ r/2 behind it, docs/design.md §4).
    MeshList drops = { make_cap(c.x - 0.03f, c.z, sc.plane_y, 0.015f, 75.0f),
        make_sphere(c + V3f(0.02f, 0.016f, 0), 0.01f, 48, 96) };
    std::string why;
    ASSERT_TRUE(is_watertight(drops[0], &why)) << why;
    ASSERT_GT(signed_volume(drops[0]), 0.0);
    DropletRenderSettings s; // 16 spp: the default photon density (it scales with spp)
    s.make_passes = true;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    EXPECT_GT(r.stats.traced_fraction, 0.0);
    EXPECT_LT(r.stats.traced_fraction, 0.5); // a small droplet changes a small part
    const auto photo = pixels(sc.photo), aug = pixels(r.I_aug), naug = pixels(r.I_naug),
               M = pixels(r.M);
    dump(r.I_aug, "footprint_aug");
    dump(r.I_naug, "footprint_naug");
    dump(r.passes, "footprint_passes");
    ImageBuf fin = differential_composite(sc.photo, r.I_aug, r.I_naug, r.M);
    const auto final_px = pixels(fin);
    const size_t n = size_t(sc.tc.width) * sc.tc.height;
    size_t untouched = 0;
    for (size_t i = 0; i < n; ++i) {
        bool same = M[i] == 0.0f;
        for (int ch = 0; ch < 3; ++ch)
            same = same && std::memcmp(&aug[3 * i + ch], &naug[3 * i + ch], sizeof(float)) == 0;
        if (!same)
            continue;
        ++untouched;
        for (int ch = 0; ch < 3; ++ch)
            ASSERT_EQ(0, std::memcmp(&final_px[3 * i + ch], &photo[3 * i + ch], sizeof(float)))
                << "pixel " << i;
    }
    // Every pixel outside the traced footprint is untouched (and some inside).
    EXPECT_GE(double(untouched), (1.0 - r.stats.traced_fraction) * n);

    // The droplet casts a shadow (darker than I_naug) with a caustic core
    // brighter than the sunlit leaf: a water cap focuses the sun (ball lens).
    double min_ratio = 10, max_ratio = 0;
    for (size_t i = 0; i < n; ++i) {
        if (M[i] > 0.0f)
            continue;
        const double ratio = (aug[3 * i + 1]) / naug[3 * i + 1];
        min_ratio = std::min(min_ratio, ratio);
        max_ratio = std::max(max_ratio, ratio);
    }
    std::printf("off-droplet I_aug/I_naug (G): min %.3f max %.3f\n", min_ratio, max_ratio);
    EXPECT_LT(min_ratio, 0.6); // shadow: most of the sunlight is gone somewhere
    EXPECT_GT(max_ratio, 1.5); // caustic core (3.45 with the default 12 photons/px², σ 0.8 px)
}

TEST(DropletRender, EnergyIsConservedWithinTwoPercent)
{
    // Oracle: sun power entering a sphere of radius r is E_sun·πr² (its
    // cross-section; closed form). With no absorption it must all reach the
    // proxy or escape: entering (analytic) = deposited + escaped + lost, 2 %.
    // The density estimate must keep that power: Σ E_c·area = deposited.
    PlaneScene sc(128, 96);
    const V3f c = sc.plane_point(64, 48);
    const float radius = 0.01f;
    MeshList drops = { make_sphere(c + V3f(0, 0.025f, 0), radius, 64, 128) };
    DropletRenderSettings s;
    s.spp = 1;
    s.photons = 64;
    s.sun_diameter = 0; // the cross-section is exact for a parallel beam
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    const auto& st = r.stats;
    for (int ch = 0; ch < 3; ++ch) {
        const double analytic = sc.esun[ch] * k_pi * radius * radius;
        const double out = st.photon_power_deposited[ch] + st.photon_power_escaped[ch]
            + st.photon_power_lost[ch];
        std::printf("channel %d: analytic %.6g entering %.6g deposited %.6g escaped %.6g lost "
                    "%.3g grid %.6g\n",
            ch, analytic, st.photon_power_entering[ch], st.photon_power_deposited[ch],
            st.photon_power_escaped[ch], st.photon_power_lost[ch], st.caustic_power_in_grid[ch]);
        EXPECT_NEAR(st.photon_power_entering[ch], analytic, 0.02 * analytic);
        EXPECT_NEAR(out, analytic, 0.02 * analytic);
        EXPECT_NEAR(st.caustic_power_in_grid[ch], st.photon_power_deposited[ch],
            0.02 * st.photon_power_deposited[ch]);
        // Most of the light goes through to the leaf (Fresnel loses a few %).
        EXPECT_GT(st.photon_power_deposited[ch], 0.8 * analytic);
    }
}

namespace {

/// Cosine-weighted hemispherical average of the Fresnel reflectance met from
/// the side of index eta_i: R̄ = ∫₀^{π/2} R(θ)·2 sinθ cosθ dθ (midpoint rule,
/// 20 000 steps; total internal reflection included).
double
hemispherical_reflectance(float eta_i, float eta_t)
{
    const int steps = 20000;
    double sum = 0;
    for (int k = 0; k < steps; ++k) {
        const double theta = (k + 0.5) / steps * 0.5 * k_pi;
        sum += fresnel_dielectric(float(std::cos(theta)), eta_i, eta_t) * 2 * std::sin(theta)
            * std::cos(theta);
    }
    return sum * 0.5 * k_pi / steps;
}

/// A flat water layer 2 mm deep over a diffuse floor y = −1 (albedo a per
/// channel), seen from 60° above the horizon: far wider than the view, so its
/// closed form is the infinite layer's. Light entering through the surface
/// gives the floor E_0; the floor sends a·E_f back up, of which the fraction
/// R̄_int (Fresnel + total internal reflection, cosine-averaged) returns, so
/// E_f = E_0 / (1 − a·R̄_int). The camera sees through the surface
/// L = R(θ_v)·L_reflected + (1 − R(θ_v))·a·E_f / (π n²): the floor's radiance
/// in water, divided by n² on the way out (L/n² is invariant along a ray).
struct WaterLayerScene {
    TestCamera tc;
    float plane_y = -1.0f, depth = 0.002f, n = 1.333f;
    V3f albedo { 0.5f, 0.3f, 0.7f };
    ImageBuf photo, proxy;
    MeshList drops;
    WaterLayerScene()
    {
        tc.width = 64, tc.height = 48, tc.hfov = 30, tc.pitch = -60;
        proxy = make_plane_proxy(tc, V3f(0, plane_y, 0), V3f(0, 1, 0));
        photo = constant_photo(tc, 0.1f);
        drops.push_back(make_slab(-2.0f, 2.0f, -3.0f, 0.0f, plane_y, depth));
    }
    ImageBuf solve(const V3f& esun, const V3f& sundir, const V3f& lenv) const
    {
        const V3f a = albedo;
        return make_solve(
            tc, [a](int, int) { return a; }, esun, sundir, lenv);
    }
    /// Mean over the central half of the image of rendered / closed-form, per
    /// channel; `floor_irradiance` E_f and the radiance reflected by the surface.
    V3f mean_ratio(const ImageBuf& aug, const V3f& floor_irradiance, const V3f& reflected) const
    {
        const Camera cam = tc.camera();
        double sum[3] = { 0, 0, 0 };
        int count = 0;
        for (int y = tc.height / 4; y < 3 * tc.height / 4; ++y)
            for (int x = tc.width / 4; x < 3 * tc.width / 4; ++x) {
                const Imath::V3d d = cam.ray_direction(x + 0.5, y + 0.5);
                const float R = fresnel_dielectric(float(-d.y), 1.0f, n);
                float px[3];
                aug.getpixel(x, y, px, 3);
                for (int c = 0; c < 3; ++c) {
                    const double closed = R * reflected[c]
                        + (1 - R) * albedo[c] * floor_irradiance[c] / (k_pi * n * n);
                    sum[c] += px[c] / closed;
                }
                ++count;
            }
        return V3f(float(sum[0] / count), float(sum[1] / count), float(sum[2] / count));
    }
};

} // namespace

TEST(DropletRender, EnergyUnderAWaterCapBalancesAndTheSurfaceTraps)
{
    // Oracle: a resting hemisphere (contact angle 90°) of radius r under a sun
    // at the zenith intercepts E_sun·πr² (its shadow is the base disc; closed
    // form): entering = deposited on the leaf + escaped + lost, and the
    // density estimate keeps the deposited power. The leaf under the water
    // reflects a·E back into the water, where the surface returns part of it
    // (the flat-layer tests check how much): the water pass adds that light,
    // more than nothing and, for a hemisphere whose surface meets the leaf's
    // light nearly head-on, far less than a flat layer's a·R̄_int/(1 − a·R̄_int).
    PlaneScene sc(128, 96);
    const V3f c = sc.plane_point(64, 48);
    const float radius = 0.01f;
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, radius, 90.0f, 48, 144) };
    DropletRenderSettings s;
    s.spp = 1;
    s.photons = 1024; // 64 photons per pixel² at this spp
    s.water_rays = 1024; // 64 paths per node at this spp
    s.sun_diameter = 0;
    s.sundir = Imath::V3f(0.0f, 1.0f, 0.0f);
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    const auto& st = r.stats;
    const double r_int = hemispherical_reflectance(1.333f, 1.0f);
    for (int ch = 0; ch < 3; ++ch) {
        const double analytic = sc.esun[ch] * k_pi * radius * radius;
        const double out = st.photon_power_deposited[ch] + st.photon_power_escaped[ch]
            + st.photon_power_lost[ch];
        std::printf("cap, channel %d: analytic %.6g entering %.6g deposited %.6g escaped %.6g "
                    "lost %.3g grid %.6g; trapped +%.2f %%\n",
            ch, analytic, st.photon_power_entering[ch], st.photon_power_deposited[ch],
            st.photon_power_escaped[ch], st.photon_power_lost[ch], st.caustic_power_in_grid[ch],
            100 * st.sun_trapped_fraction[ch]);
        EXPECT_NEAR(st.photon_power_entering[ch], analytic, 0.01 * analytic);
        EXPECT_NEAR(out, st.photon_power_entering[ch], 1e-6 * analytic);
        EXPECT_NEAR(st.caustic_power_in_grid[ch], st.photon_power_deposited[ch],
            0.02 * st.photon_power_deposited[ch]);
        const double a = ch == 1 ? 0.45 : 0.0; // PlaneScene's green albedo (the others vary)
        if (a > 0) {
            EXPECT_GT(st.sun_trapped_fraction[ch], 0.005);
            EXPECT_LT(st.sun_trapped_fraction[ch], a * r_int / (1 - a * r_int));
        }
    }
}

TEST(DropletRender, WaterLayerUnderUniformSkyMatchesClosedForm)
{
    // Oracle: the closed form of WaterLayerScene with E_0 = π·L·(1 − R̄_ext)
    // (a uniform sky L seen through the surface) and R̄_int = 1 − (1 − R̄_ext)/n²
    // (reciprocity; checked against the direct integral here).
    WaterLayerScene sc;
    const V3f L(0.2f, 0.25f, 0.35f);
    const ImageBuf env = make_panorama(256, 128, [L](const V3f&) { return L; });
    const double r_ext = hemispherical_reflectance(1.0f, sc.n),
                 r_int = hemispherical_reflectance(sc.n, 1.0f);
    EXPECT_NEAR(r_int, 1 - (1 - r_ext) / (sc.n * sc.n), 1e-4);
    V3f e_floor, e_no_trap;
    for (int c = 0; c < 3; ++c) {
        e_no_trap[c] = float(k_pi * L[c] * (1 - r_ext));
        e_floor[c] = float(e_no_trap[c] / (1 - sc.albedo[c] * r_int));
    }
    DropletRenderSettings s;
    s.spp = 64;
    DropletRenderResult r;
    ASSERT_TRUE(
        droplet_render(r, sc.photo, sc.proxy, sc.solve(V3f(0), V3f(0, 1, 0), L), env, sc.drops, s))
        << r.geterror(false);
    dump(r.I_aug, "layer_sky_aug");
    const V3f ratio = sc.mean_ratio(r.I_aug, e_floor, L);
    // What the closed form would be without the trapping, and without 1/n²
    // (the two effects this test exists for), relative to the full one.
    const V3f no_trap = sc.mean_ratio(r.I_aug, e_no_trap, L);
    std::printf("water layer, uniform sky: R_ext %.4f R_int %.4f; rendered / closed form %.4f "
                "%.4f %.4f (vs the form without trapping %.3f %.3f %.3f)\n",
        r_ext, r_int, ratio.x, ratio.y, ratio.z, no_trap.x, no_trap.y, no_trap.z);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(ratio[c], 1.0f, 0.01f) << "channel " << c;
        EXPECT_GT(no_trap[c], 1.05f) << "channel " << c; // the test can tell trapping apart
    }
}

TEST(DropletRender, WaterLayerUnderTheSunMatchesClosedForm)
{
    // Oracle: the closed form of WaterLayerScene with E_0 = E_sun·cos θ_s·
    // (1 − R(θ_s)) — a parallel beam refracted through a flat surface keeps
    // its power per unit floor area, less Fresnel — carried by photons that
    // bounce on the floor under water (black sky, sun behind the camera so no
    // glint is in view).
    WaterLayerScene sc;
    const V3f esun(3.0f, 2.5f, 2.0f), sundir = V3f(0.0f, 0.8f, 0.6f).normalized();
    const ImageBuf env = make_panorama(256, 128, [](const V3f&) { return V3f(0); });
    const double r_int = hemispherical_reflectance(sc.n, 1.0f);
    const float R_sun = fresnel_dielectric(sundir.y, 1.0f, sc.n);
    V3f e_floor, e_no_trap;
    for (int c = 0; c < 3; ++c) {
        e_no_trap[c] = esun[c] * sundir.y * (1 - R_sun);
        e_floor[c] = float(e_no_trap[c] / (1 - sc.albedo[c] * r_int));
    }
    DropletRenderSettings s;
    // The layer is far wider than the view, so few of a droplet's photons land
    // in it: 16× the default density, no cap, for a mean within ±0.3 %.
    s.photons = 192;
    s.max_photons = 100000000;
    DropletRenderResult r;
    ASSERT_TRUE(
        droplet_render(r, sc.photo, sc.proxy, sc.solve(esun, sundir, V3f(0)), env, sc.drops, s))
        << r.geterror(false);
    dump(r.I_aug, "layer_sun_aug");
    const V3f ratio = sc.mean_ratio(r.I_aug, e_floor, V3f(0));
    const V3f no_trap = sc.mean_ratio(r.I_aug, e_no_trap, V3f(0));
    std::printf("water layer, sun: R(θ_s) %.4f; rendered / closed form %.4f %.4f %.4f (vs the "
                "form without trapping %.3f %.3f %.3f)\n",
        R_sun, ratio.x, ratio.y, ratio.z, no_trap.x, no_trap.y, no_trap.z);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(ratio[c], 1.0f, 0.01f) << "channel " << c;
        EXPECT_GT(no_trap[c], 1.05f) << "channel " << c;
    }
}

TEST(DropletRender, WhiteFurnaceWithADropletIsUniform)
{
    // Oracle (conservation): a white Lambertian floor (albedo 1) under a
    // uniform sky L with no sun has radiance L everywhere, and a drop of clear
    // water on it changes nothing — no surface absorbs, so the radiance in air
    // stays L in every direction (n²L in the water). The camera must see L on
    // the droplet (its floor through the water: n²L in water × T/n², plus R·L
    // reflected), on its shadowed surround and everywhere else, within 1 %
    // on the mean of the droplet pixels.
    PlaneScene sc(96, 72);
    const V3f L(0.2f, 0.25f, 0.35f);
    sc.albedo = [](int, int) { return V3f(1.0f); };
    sc.solve = make_solve(sc.tc, sc.albedo, V3f(0), sc.sundir, L);
    sc.env = make_panorama(256, 128, [L](const V3f&) { return L; });
    sc.photo.reset(OIIO::ImageSpec(sc.tc.width, sc.tc.height, 3, OIIO::TypeFloat));
    const float lv[3] = { L.x, L.y, L.z };
    OIIO::ImageBufAlgo::fill(sc.photo, lv);
    const V3f c = sc.plane_point(48, 36);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.03f, 80.0f, 48, 144) };
    DropletRenderSettings s;
    s.spp = 64;
    // With albedo 1 nothing decays a path trapped by total internal reflection
    // near the contact line, so it needs more interactions than the default
    // 12 (which loses 0.9 % of the droplet's mean here, 19 % at its front
    // contact line; with a leaf's albedo the trapped light decays as a^k).
    s.depth = 48;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    dump(r.I_aug, "furnace_aug");
    double drop_sum[3] = { 0, 0, 0 }, max_dev = 0;
    int drop_count = 0;
    for (int y = 0; y < sc.tc.height; ++y)
        for (int x = 0; x < sc.tc.width; ++x) {
            float px[3], m;
            r.I_aug.getpixel(x, y, px, 3);
            r.M.getpixel(x, y, &m, 1);
            for (int ch = 0; ch < 3; ++ch)
                max_dev = std::max(max_dev, std::fabs(px[ch] / L[ch] - 1.0));
            if (m < 1.0f)
                continue;
            for (int ch = 0; ch < 3; ++ch)
                drop_sum[ch] += px[ch] / L[ch];
            ++drop_count;
        }
    ASSERT_GT(drop_count, 100);
    std::printf("white furnace: %d droplet pixels, mean / L %.4f %.4f %.4f; largest pixel "
                "deviation %.3f\n",
        drop_count, drop_sum[0] / drop_count, drop_sum[1] / drop_count, drop_sum[2] / drop_count,
        max_dev);
    for (int ch = 0; ch < 3; ++ch)
        EXPECT_NEAR(drop_sum[ch] / drop_count, 1.0, 0.01) << "channel " << ch;
    EXPECT_LT(max_dev, 0.1); // single pixels: Monte Carlo noise only
}

TEST(DropletRender, SkyBlockedBySphereMatchesFormFactor)
{
    // Oracle (closed form): a sphere of radius R whose centre is at distance d
    // from a surface point, seen at angle β from its normal and entirely above
    // its horizon, blocks the irradiance π·L·(R/d)²·cos β of a uniform sky L
    // (the sphere's form factor). With caustics=0 the droplet blocks the sky
    // and, with no sun, I_aug/I_naug = 1 − (R/d)²·cos β on the plane around it.
    // Checked with ΔE_env at every pixel (env_step=1) and on the interpolated
    // grid (env_step=2, the default).
    PlaneScene sc(160, 120);
    const V3f c = sc.plane_point(80, 60) + V3f(0, 0.025f, 0);
    const float radius = 0.01f;
    MeshList drops = { make_sphere(c, radius, 96, 192) };
    for (int step : { 1, 2, 3 }) {
        DropletRenderSettings s;
        s.spp = 1;
        s.caustics = false;
        s.esun = Imath::V3f(0.0f, 0.0f, 0.0f);
        s.env_rays = 1024; // at 16 spp: 64 cone rays per pixel at this spp = 1
        s.env_step = step;
        s.margin = 3;
        DropletRenderResult r;
        ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
            << r.geterror(false);
        double sum_rel = 0, sum_blocked = 0;
        int count = 0;
        for (int y = 0; y < sc.tc.height; ++y)
            for (int x = 0; x < sc.tc.width; ++x) {
                float m = 0, aug[3], naug[3];
                r.M.getpixel(x, y, &m, 1);
                if (m > 0)
                    continue;
                const V3f p = sc.plane_point(x + 0.5, y + 0.5);
                const V3f to_c = c - p;
                const float d = to_c.length();
                const float cos_beta = to_c.y / d; // plane normal +Y
                const float blocked = radius * radius / (d * d) * cos_beta;
                if (blocked < 0.03f)
                    continue; // faint: well inside the box, but noise dominates
                r.I_aug.getpixel(x, y, aug, 3);
                r.I_naug.getpixel(x, y, naug, 3);
                const float ours = 1.0f - aug[1] / naug[1];
                sum_rel += std::abs(ours - blocked) / blocked;
                sum_blocked += blocked;
                ++count;
            }
        ASSERT_GT(count, 200);
        const double mean_rel = sum_rel / count;
        std::printf("sky blocked by a sphere, env_step %d: %d pixels (mean blocked %.3f), mean "
                    "relative error %.2f %%\n",
            step, count, sum_blocked / count, 100 * mean_rel);
        // 64 uniform cone rays per pixel: a few % per pixel, ≤ 3 % on the mean.
        EXPECT_LT(mean_rel, 0.03) << "env_step " << step;
    }
}

TEST(DropletRender, AdaptiveSamplingKeepsTheErrorOfFullSampling)
{
    // Oracle: the same scene at 256 spp without adaptivity (the converged
    // estimator). Adaptive 16 spp keeps first-pass pixels only where their
    // samples and corners agree, so its error against the reference must stay
    // that of full 16 spp (within 25 %), coverage M included, with fewer rays.
    PlaneScene sc(96, 72);
    const V3f c = sc.plane_point(48, 36);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.012f, 80.0f, 32, 96) };
    auto render = [&](int spp, float adaptive, DropletRenderResult& r) {
        DropletRenderSettings s;
        s.spp = spp;
        s.adaptive = adaptive;
        s.sun_glints = false; // glints: sub-pixel sparkles dominate any RMSE
        ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
            << r.geterror(false);
    };
    DropletRenderResult ref, full, adapt;
    render(256, 0.0f, ref);
    render(16, 0.0f, full);
    render(16, DropletRenderSettings().adaptive, adapt);
    auto rmse = [&](const DropletRenderResult& r, bool coverage) {
        double sum = 0;
        int n = 0;
        for (int y = 0; y < sc.tc.height; ++y)
            for (int x = 0; x < sc.tc.width; ++x) {
                float a[3], b[3];
                const ImageBuf& A = coverage ? r.M : r.I_aug;
                const ImageBuf& B = coverage ? ref.M : ref.I_aug;
                const int nc = coverage ? 1 : 3;
                A.getpixel(x, y, a, nc);
                B.getpixel(x, y, b, nc);
                for (int ch = 0; ch < nc; ++ch, ++n)
                    sum += double(a[ch] - b[ch]) * (a[ch] - b[ch]);
            }
        return std::sqrt(sum / n);
    };
    const double e_full = rmse(full, false), e_adapt = rmse(adapt, false);
    const double m_full = rmse(full, true), m_adapt = rmse(adapt, true);
    std::printf("adaptive vs full 16 spp against 256 spp: RMSE I_aug %.5f vs %.5f, M %.5f vs %.5f; "
                "rays %zu vs %zu\n",
        e_adapt, e_full, m_adapt, m_full, adapt.stats.total_rays, full.stats.total_rays);
    EXPECT_LE(e_adapt, 1.25 * e_full);
    EXPECT_LE(m_adapt, 1.25 * m_full);
    EXPECT_LT(adapt.stats.total_rays, full.stats.total_rays);
}

TEST(DropletRender, SunGlintEnergyIsStableAcrossSeedsWithoutFireflies)
{
    // A sun glint is a tiny, very bright image of the sun disc (E_sun/Ω_sun)
    // in the droplet. Its energy (Σ over the image of what the sun disc adds,
    // glints on − off with the same random numbers) must not be a lottery of
    // which sample hit the disc: across seeds it varies < 10 % (relative
    // standard deviation) and its mean is that of a 256-spp render (the
    // converged estimator) within 10 %; and no pixel exceeds 4× the median of
    // its 3×3 neighbourhood unless the 256-spp render's does too.
    PlaneScene sc(160, 120);
    const V3f c = sc.plane_point(80, 60);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.008f, 75.0f, 32, 96),
        make_cap(c.x + 0.03f, c.z + 0.01f, sc.plane_y, 0.004f, 85.0f, 32, 96) };
    auto render = [&](unsigned seed, int spp, bool glints) {
        DropletRenderSettings s;
        s.seed = seed;
        s.spp = spp;
        s.sun_glints = glints;
        DropletRenderResult r;
        EXPECT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
            << r.geterror(false);
        return pixels(r.I_aug);
    };
    auto glint_energy = [&](unsigned seed, int spp) {
        const auto on = render(seed, spp, true), off = render(seed, spp, false);
        double sum = 0;
        for (size_t i = 0; i < on.size(); ++i)
            sum += double(on[i]) - off[i];
        return sum;
    };
    const int W = sc.tc.width, H = sc.tc.height;
    auto fireflies = [&](const std::vector<float>& img) {
        std::vector<uint8_t> out(size_t(W) * H, 0);
        for (int y = 1; y + 1 < H; ++y)
            for (int x = 1; x + 1 < W; ++x) {
                float v[9];
                int k = 0;
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx)
                        v[k++] = img[3 * (size_t(y + dy) * W + x + dx) + 1];
                std::nth_element(v, v + 4, v + 9);
                out[size_t(y) * W + x] = img[3 * (size_t(y) * W + x) + 1] > 4.0f * v[4];
            }
        return out;
    };
    std::vector<double> energy;
    for (unsigned seed : { 1u, 2u, 3u, 4u, 5u, 6u })
        energy.push_back(glint_energy(seed, 16));
    double mean = 0, var = 0;
    for (double e : energy)
        mean += e / energy.size();
    for (double e : energy)
        var += (e - mean) * (e - mean) / (energy.size() - 1);
    const double reference = glint_energy(9, 256);
    const auto ref_flags = fireflies(render(9, 256, true));
    size_t unmatched = 0, flagged = 0;
    for (unsigned seed : { 1u, 2u, 3u }) {
        const auto flags = fireflies(render(seed, 16, true));
        for (size_t i = 0; i < flags.size(); ++i) {
            flagged += flags[i];
            unmatched += flags[i] && !ref_flags[i];
        }
    }
    std::printf(
        "sun glint energy at 16 spp over 6 seeds: mean %.5g, relative sd %.2f %%; 256 spp "
        "%.5g (ratio %.3f); pixels > 4x their 3x3 median in 3 renders: %zu, of which not in "
        "the 256-spp render: %zu\n",
        mean, 100 * std::sqrt(var) / mean, reference, mean / reference, flagged, unmatched);
    EXPECT_GT(reference, 0.0);
    EXPECT_LT(std::sqrt(var), 0.1 * mean);
    EXPECT_NEAR(mean / reference, 1.0, 0.1);
    EXPECT_EQ(unmatched, 0u);
}

TEST(DropletRender, BitIdenticalForOneAndTwoThreads)
{
    PlaneScene sc(64, 48);
    const V3f c = sc.plane_point(32, 24);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.012f, 80.0f) };
    DropletRenderSettings s;
    s.make_passes = true;
    s.spp = 4;
    DropletRenderResult r1, r2;
    ASSERT_TRUE(droplet_render(r1, sc.photo, sc.proxy, sc.solve, sc.env, drops, s, {}, 1));
    ASSERT_TRUE(droplet_render(r2, sc.photo, sc.proxy, sc.solve, sc.env, drops, s, {}, 2));
    for (auto [a, b] : { std::pair { &r1.I_aug, &r2.I_aug }, std::pair { &r1.M, &r2.M },
             std::pair { &r1.passes, &r2.passes } }) {
        const auto pa = pixels(*a), pb = pixels(*b);
        ASSERT_EQ(pa.size(), pb.size());
        EXPECT_EQ(0, std::memcmp(pa.data(), pb.data(), pa.size() * sizeof(float)));
    }
}

// A region of interest is the same render cut out: its pixels bit-identical
// to the full render (photons, the water map and the sky-light grid are the
// whole image's); outside it I_aug = I_naug and M = 0. This is what lets a
// farm split a frame into tiles.
TEST(DropletRender, RegionOfInterestIsTheFullRenderCutOut)
{
    PlaneScene sc(64, 48);
    const V3f c = sc.plane_point(30, 22);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.012f, 80.0f) };
    DropletRenderSettings s;
    s.spp = 4;
    DropletRenderResult full, part;
    ASSERT_TRUE(droplet_render(full, sc.photo, sc.proxy, sc.solve, sc.env, drops, s));
    const OIIO::ROI roi(20, 41, 13, 30); // crosses the droplet and its shadow
    ASSERT_TRUE(droplet_render(part, sc.photo, sc.proxy, sc.solve, sc.env, drops, s, roi))
        << part.geterror(false);
    const auto fa = pixels(full.I_aug), pa = pixels(part.I_aug), pn = pixels(part.I_naug);
    const auto fm = pixels(full.M), pm = pixels(part.M);
    const int W = 64, nch = full.I_aug.nchannels();
    size_t inside = 0, changed_inside = 0;
    for (int y = 0; y < 48; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            const bool in = roi.contains(x, y);
            inside += in;
            EXPECT_EQ(pm[i], in ? fm[i] : 0.0f) << x << "," << y;
            for (int ch = 0; ch < nch; ++ch) {
                const size_t k = i * nch + ch;
                EXPECT_EQ(pa[k], in ? fa[k] : pn[k]) << x << "," << y << " channel " << ch;
                changed_inside += in && fa[k] != pn[k];
            }
        }
    EXPECT_EQ(inside, size_t(21 * 17));
    EXPECT_GT(changed_inside, 100u)
        << "the region must hold droplet pixels for the test to mean anything";
}

// --- Bad input -----------------------------------------------------------------

TEST(DropletRenderBadInput, PanoramaWithNanInfNegativeWarnsAndNoNanOut)
{
    PlaneScene sc(48, 36);
    float bad[3] = { std::nanf(""), INFINITY, -1.0f };
    sc.env.setpixel(10, 10, bad, 3);
    sc.env.setpixel(100, 60, bad, 3);
    const V3f c = sc.plane_point(24, 18);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.01f, 70.0f) };
    DropletRenderSettings s;
    s.make_passes = true;
    s.spp = 4;
    s.trace_all = true;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    EXPECT_TRUE(any_warning_contains(r, "NaN, infinite or negative")) << "no warning";
    for (const ImageBuf* b : { &r.I_aug, &r.I_naug, &r.M, &r.passes })
        for (float v : pixels(*b))
            ASSERT_TRUE(std::isfinite(v));
}

TEST(DropletRenderBadInput, DropletOutsideTheImageOrOffTheProxyWarns)
{
    PlaneScene sc(48, 36);
    // Far to the side: outside the image.
    MeshList outside = { make_cap(5.0f, -0.5f, sc.plane_y, 0.01f, 70.0f) };
    DropletRenderSettings s;
    s.spp = 1;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, outside, s));
    EXPECT_TRUE(any_warning_contains(r, "outside the image"));
    // On screen, but the proxy covers nothing: off the proxy.
    ImageBuf empty_proxy = make_plane_proxy(sc.tc, V3f(0, sc.plane_y, 0), V3f(0, 1, 0), false);
    const V3f c = sc.plane_point(24, 18);
    MeshList on_screen = { make_cap(c.x, c.z, sc.plane_y, 0.01f, 70.0f) };
    ASSERT_TRUE(droplet_render(r, sc.photo, empty_proxy, sc.solve, sc.env, on_screen, s));
    EXPECT_TRUE(any_warning_contains(r, "off the proxy"));
    for (float v : pixels(r.I_aug))
        ASSERT_TRUE(std::isfinite(v));
}

TEST(DropletRenderBadInput, OverlappingDropletsWarnAndRenderAsUnion)
{
    PlaneScene sc(48, 36);
    const V3f c = sc.plane_point(24, 18);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.012f, 70.0f),
        make_cap(c.x + 0.008f, c.z, sc.plane_y, 0.012f, 70.0f) };
    DropletRenderSettings s;
    s.spp = 2;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s));
    EXPECT_TRUE(any_warning_contains(r, "overlap"));
    for (float v : pixels(r.I_aug))
        ASSERT_TRUE(std::isfinite(v));
    // Two separate droplets do not warn.
    drops[1] = make_cap(c.x + 0.05f, c.z, sc.plane_y, 0.012f, 70.0f);
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s));
    EXPECT_FALSE(any_warning_contains(r, "overlap"));
}

TEST(DropletRenderBadInput, ZeroSamplesFailsWithAMessage)
{
    PlaneScene sc(16, 12);
    DropletRenderSettings s;
    s.spp = 0;
    DropletRenderResult r;
    EXPECT_FALSE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, {}, s));
    EXPECT_NE(r.geterror(false).find("spp"), std::string::npos) << r.geterror(false);
    // And the declaration refuses spp=0 on the command line.
    DropletRenderOp op;
    Params p(&op.decl());
    std::string why;
    EXPECT_FALSE(p.set("spp", "0", &why));
    EXPECT_NE(why.find("spp"), std::string::npos);
}

TEST(DropletRenderBadInput, EmptySceneWarnsAndIsIdentity)
{
    PlaneScene sc(16, 12);
    DropletRenderOp op;
    OpContext ctx;
    MeshList empty_list;
    std::vector<Item> in = { Item::colour(sc.photo, "lin_rec709"), Item::data(sc.proxy),
        Item::data(sc.solve), Item::colour(sc.env, "lin_rec709"), Item::mesh(empty_list) },
                      out;
    ASSERT_TRUE(op.run(ctx, in, Params(&op.decl()), out)) << ctx.error;
    bool warned = false;
    for (const auto& w : ctx.warnings)
        warned = warned || w.find("empty") != std::string::npos;
    EXPECT_TRUE(warned);
    EXPECT_EQ(out[1].image, in[0].image);
    // A list with one mesh without triangles: a warning naming the droplet.
    MeshList degenerate(1);
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, degenerate, {}));
    EXPECT_TRUE(any_warning_contains(r, "droplet 0 is empty"));
    EXPECT_TRUE(r.identity);
}

TEST(DropletRenderBadInput, MissingMetadataOrChannelsFailsClearly)
{
    PlaneScene sc(16, 12);
    ImageBuf no_sun = sc.solve;
    no_sun.specmod().erase_attribute("dfx:Esun");
    DropletRenderResult r;
    EXPECT_FALSE(droplet_render(r, sc.photo, sc.proxy, no_sun, sc.env, {}, {}));
    EXPECT_NE(r.geterror(false).find("dfx:Esun"), std::string::npos) << r.geterror(false);
    ImageBuf small_proxy = make_plane_proxy(TestCamera(), V3f(0, -1, 0), V3f(0, 1, 0));
    EXPECT_FALSE(droplet_render(r, sc.photo, small_proxy, sc.solve, sc.env, {}, {}));
    EXPECT_NE(r.geterror(false).find("proxy is"), std::string::npos) << r.geterror(false);
}

// Oracle: a photo made with the solve's sky visibility and interreflection
// (docs/design.md §6: I = (a/π)(E_sun·max(n·l, 0) + π·V·L_env + R)), V and R
// given per pixel in the SOLVE's sky.V and bounce.* channels: I_naug must
// reproduce it, as it does the plain model.
TEST(DropletRender, NaugUsesTheSolvesSkyVisibilityAndBounce)
{
    PlaneScene sc;
    const int W = 96, H = 72;
    auto vis = [](int x, int y) { return 0.55f + 0.4f * float(x) / W * float(H - y) / H; };
    auto bounce = [](int x, int) { return V3f(0.05f, 0.08f, 0.02f) * (float(x) / W); };
    ImageBuf solve2;
    {
        OIIO::ImageSpec spec = sc.solve.spec();
        spec.nchannels = 9;
        spec.channelnames = { "albedo.R", "albedo.G", "albedo.B", "specular.k", "stroke.mask",
            "sky.V", "bounce.R", "bounce.G", "bounce.B" };
        spec.attribute("dfx:Cmodel", "visibility");
        solve2.reset(spec, OIIO::InitializePixels::Yes);
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                float q[5];
                sc.solve.getpixel(x, y, q, 5);
                const V3f b = bounce(x, y);
                const float px[9] = { q[0], q[1], q[2], q[3], q[4], vis(x, y), b.x, b.y, b.z };
                solve2.setpixel(x, y, px, 9);
            }
    }
    const float ndotl = std::max(0.0f, sc.sundir.y);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const V3f a = sc.albedo(x, y), b = bounce(x, y);
            float px[3];
            for (int c = 0; c < 3; ++c)
                px[c] = a[c] / float(k_pi)
                    * (sc.esun[c] * ndotl + float(k_pi) * vis(x, y) * sc.sky_radiance[c] + b[c]);
            sc.photo.setpixel(x, y, px, 3);
        }
    const V3f c = sc.plane_point(48, 36);
    MeshList drops = { make_cap(c.x, c.z, sc.plane_y, 0.01f, 70.0f) };
    DropletRenderSettings s;
    s.spp = 4;
    DropletRenderResult r, plain;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, solve2, sc.env, drops, s))
        << r.geterror(false);
    ASSERT_TRUE(droplet_render(plain, sc.photo, sc.proxy, sc.solve, sc.env, drops, s));
    const auto photo = pixels(sc.photo), naug = pixels(r.I_naug), naug0 = pixels(plain.I_naug);
    double max_rel = 0, max_rel_plain = 0;
    for (size_t i = 0; i < photo.size(); ++i) {
        max_rel = std::max(max_rel, std::fabs(double(naug[i]) - photo[i]) / photo[i]);
        max_rel_plain = std::max(max_rel_plain, std::fabs(double(naug0[i]) - photo[i]) / photo[i]);
    }
    std::printf("I_naug with sky.V/bounce vs photo: max relative difference %.3g (without the "
                "channels %.3g)\n",
        max_rel, max_rel_plain);
    EXPECT_LT(max_rel, 0.01);
    EXPECT_GT(max_rel_plain, 0.1); // the control: the plain sky cannot reproduce this photo
}

// --- Depth of field ---------------------------------------------------------------

namespace {

// A water cap on a wall facing the camera at depth D: everything the droplet
// changes (itself, its shadow, its caustic) lies at nearly one depth, where a
// thin lens images the scene as the pinhole image convolved with a uniform
// disc of radius c = f·A·|1/focus − 1/D| (docs/design.md §1).
struct WallScene {
    TestCamera tc;
    float depth = 1.0f;
    V3f sundir = V3f(-0.5f, 0.6f, 0.62f).normalized();
    V3f esun { 3.0f, 2.8f, 2.5f };
    V3f sky { 0.20f, 0.25f, 0.35f };
    ImageBuf photo, proxy, solve, env;
    MeshList drops;
    WallScene()
    {
        tc.width = 96, tc.height = 72, tc.hfov = 40;
        proxy = make_plane_proxy(tc, V3f(0, 0, -depth), V3f(0, 0, 1));
        auto albedo = [](int x, int y) {
            return V3f(0.25f + 0.2f * float((x / 5 + y / 5) % 2), 0.45f, 0.2f);
        };
        solve = make_solve(tc, albedo, esun, sundir, sky);
        const V3f L = sky;
        env = make_panorama(256, 128, [L](const V3f&) { return L; });
        photo.reset(OIIO::ImageSpec(tc.width, tc.height, 3, OIIO::TypeFloat));
        const float ndotl = std::max(0.0f, sundir.z);
        for (int y = 0; y < tc.height; ++y)
            for (int x = 0; x < tc.width; ++x) {
                const V3f a = albedo(x, y);
                float px[3];
                for (int c = 0; c < 3; ++c)
                    px[c] = a[c] / float(k_pi) * (esun[c] * ndotl + float(k_pi) * L[c]);
                photo.setpixel(x, y, px, 3);
            }
        // A cap on the plane y = −depth, turned +90° about X onto the wall.
        TriangleMesh cap = make_cap(0.0f, 0.0f, -depth, 0.05f, 80.0f);
        for (V3f& p : cap.positions)
            p = V3f(p.x, -p.z, p.y);
        for (V3f& n : cap.normals)
            n = V3f(n.x, -n.z, n.y);
        drops = { cap };
    }
};

// I_aug − I_naug, channel-summed per pixel.
std::vector<double>
change_of(const DropletRenderResult& r)
{
    const auto a = pixels(r.I_aug), b = pixels(r.I_naug);
    std::vector<double> d(a.size() / 3, 0.0);
    for (size_t i = 0; i < d.size(); ++i)
        for (int c = 0; c < 3; ++c)
            d[i] += double(a[3 * i + c]) - double(b[3 * i + c]);
    return d;
}

// The change convolved with a uniform disc of radius c pixels (each pixel's
// weight by 16×16 sub-samples of its area inside the disc).
std::vector<double>
disc_blur(const std::vector<double>& img, int W, int H, double c)
{
    const int r = int(std::ceil(c)) + 1;
    std::vector<double> w(size_t(2 * r + 1) * (2 * r + 1), 0.0);
    double total = 0;
    for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx) {
            int inside = 0;
            for (int sy = 0; sy < 16; ++sy)
                for (int sx = 0; sx < 16; ++sx)
                    inside
                        += std::hypot(dx - 0.5 + (sx + 0.5) / 16, dy - 0.5 + (sy + 0.5) / 16) <= c;
            total += w[size_t(dy + r) * (2 * r + 1) + (dx + r)] = inside;
        }
    std::vector<double> out(img.size(), 0.0);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            double acc = 0;
            for (int dy = -r; dy <= r; ++dy)
                for (int dx = -r; dx <= r; ++dx) {
                    const int sx = x - dx, sy = y - dy;
                    if (sx >= 0 && sy >= 0 && sx < W && sy < H)
                        acc += w[size_t(dy + r) * (2 * r + 1) + (dx + r)]
                            * img[size_t(sy) * W + sx];
                }
            out[size_t(y) * W + x] = acc / total;
        }
    return out;
}

} // namespace

// Oracle: the disc convolution of the pinhole render's change (a closed-form
// property of the thin lens for a scene at one depth). The unblurred pinhole
// change is the control: it must be much farther from the oracle.
TEST(DropletRenderDepthOfField, TheChangeBlursAsTheThinLensCircleOfConfusion)
{
    WallScene sc;
    const int W = sc.tc.width, H = sc.tc.height;
    DropletRenderSettings s;
    s.spp = 64;
    DropletRenderResult pin, lens;
    ASSERT_TRUE(droplet_render(pin, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s))
        << pin.geterror(false);
    const double coc = 4.0;
    const double focus = 0.5;
    const double f_px = sc.tc.camera().focal_pixels;
    s.focus = float(focus);
    s.aperture = float(coc / (f_px * std::fabs(1 / focus - 1 / double(sc.depth))));
    ASSERT_TRUE(droplet_render(lens, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s))
        << lens.geterror(false);
    EXPECT_NEAR(lens.stats.lens_aperture, *s.aperture, 1e-6);
    EXPECT_NEAR(lens.stats.max_coc_pixels, coc, 0.3); // the droplet's depth spread
    const auto d_pin = change_of(pin), d_lens = change_of(lens);
    const auto oracle = disc_blur(d_pin, W, H, coc);
    double err_lens = 0, err_pin = 0, norm = 0, sum_lens = 0, sum_oracle = 0;
    for (size_t i = 0; i < oracle.size(); ++i) {
        err_lens += std::fabs(d_lens[i] - oracle[i]);
        err_pin += std::fabs(d_pin[i] - oracle[i]);
        norm += std::fabs(oracle[i]);
        sum_lens += d_lens[i];
        sum_oracle += oracle[i];
    }
    std::printf("thin lens c = %.1f px: relative L1 error vs the disc-blurred pinhole change "
                "%.2f %% (unblurred pinhole %.2f %%); total change %.5g vs %.5g\n",
        coc, 100 * err_lens / norm, 100 * err_pin / norm, sum_lens, sum_oracle);
    // Measured: 13.7 % (seed 0) and 13.2 % (seed 1) at 64 spp, 4.5 % without
    // the sun glint at 256 spp; the rest is the glint's sampling through the
    // lens, the droplet's own depth spread (c from 3.8 to 4 px) and parallax.
    EXPECT_LT(err_lens / norm, 0.2);
    EXPECT_GT(err_pin, 4.0 * err_lens);
    EXPECT_NEAR(sum_lens / sum_oracle, 1.0, 0.03);
}

TEST(DropletRenderDepthOfField, PinholeUnlessALensIsKnownAndApertureNeedsAFocus)
{
    WallScene sc;
    DropletRenderSettings s;
    s.spp = 4;
    DropletRenderResult a, b;
    ASSERT_TRUE(droplet_render(a, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s));
    EXPECT_EQ(a.stats.lens_aperture, 0.0);
    // The proxy's DofEstimate metadata turns the lens on; dof=0 turns it off.
    sc.proxy.specmod().attribute("dfx:focus_distance", 0.5f);
    sc.proxy.specmod().attribute("dfx:lens_aperture", 0.004f);
    ASSERT_TRUE(droplet_render(b, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s));
    EXPECT_NEAR(b.stats.lens_aperture, 0.004, 1e-9);
    EXPECT_NEAR(b.stats.lens_focus, 0.5, 1e-9);
    s.dof = false;
    ASSERT_TRUE(droplet_render(b, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s));
    EXPECT_EQ(0,
        std::memcmp(pixels(a.I_aug).data(), pixels(b.I_aug).data(),
            pixels(a.I_aug).size() * sizeof(float)));
    // An f-number: aperture = focal length / (2 N), the focal length from the
    // 35 mm equivalent of the field of view without EXIF.
    s.dof = true;
    s.fstop = 2.0f;
    s.focus = 0.6f;
    ASSERT_TRUE(droplet_render(b, sc.photo, sc.proxy, sc.solve, sc.env, sc.drops, s));
    const double f_mm = 18.0 / std::tan(0.5 * 40.0 * k_pi / 180.0);
    EXPECT_NEAR(b.stats.lens_aperture, f_mm / 1000.0 / 4.0, 1e-6);
    // An aperture with no focus distance anywhere is an error naming the fix.
    DropletRenderSettings t;
    t.aperture = 0.01f;
    WallScene plain;
    EXPECT_FALSE(
        droplet_render(b, plain.photo, plain.proxy, plain.solve, plain.env, plain.drops, t));
    EXPECT_NE(b.geterror(false).find("no focus distance"), std::string::npos) << b.geterror(false);
}

// --- Passes (issue 14) ---------------------------------------------------------

namespace {

/// Channel `name` of the passes image, per pixel.
std::vector<float>
pass_channel(const ImageBuf& passes, const char* name)
{
    const int c = passes.spec().channelindex(name);
    EXPECT_GE(c, 0) << name;
    std::vector<float> v(passes.spec().image_pixels());
    if (c >= 0)
        passes.get_pixels(OIIO::ROI(passes.xbegin(), passes.xend(), passes.ybegin(), passes.yend(),
                              0, 1, c, c + 1),
            OIIO::TypeFloat, v.data());
    return v;
}

/// (a − o) × (b − o): > 0 when o, a, b turn counter-clockwise.
double
cross2(const Imath::V2d& o, const Imath::V2d& a, const Imath::V2d& b)
{
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

/// The convex hull of `pts`, counter-clockwise (Andrew's monotone chain).
std::vector<Imath::V2d>
convex_hull(std::vector<Imath::V2d> pts)
{
    std::sort(pts.begin(), pts.end(), [](const Imath::V2d& a, const Imath::V2d& b) {
        return a.x < b.x || (a.x == b.x && a.y < b.y);
    });
    std::vector<Imath::V2d> hull(2 * pts.size());
    size_t k = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
        while (k >= 2 && cross2(hull[k - 2], hull[k - 1], pts[i]) <= 0)
            --k;
        hull[k++] = pts[i];
    }
    for (size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
        while (k >= t && cross2(hull[k - 2], hull[k - 1], pts[i]) <= 0)
            --k;
        hull[k++] = pts[i];
    }
    hull.resize(k - 1); // the first point not repeated
    return hull;
}

/// Distance from q to a convex counter-clockwise polygon (0 inside).
double
distance_to_polygon(const std::vector<Imath::V2d>& hull, const Imath::V2d& q)
{
    bool inside = true;
    double best = 1e30;
    for (size_t i = 0; i < hull.size(); ++i) {
        const Imath::V2d a = hull[i], b = hull[(i + 1) % hull.size()];
        inside = inside && cross2(a, b, q) >= 0;
        const Imath::V2d ab = b - a;
        const double t = std::clamp((q - a).dot(ab) / std::max(1e-30, ab.dot(ab)), 0.0, 1.0);
        best = std::min(best, (a + t * ab - q).length());
    }
    return inside ? 0.0 : best;
}

/// The composite rebuilt from the passes, droplets over (photo·relight + delta),
/// against DifferentialComposite's: the largest absolute difference.
double
passes_rebuild_error(const DropletRenderResult& r, const ImageBuf& photo)
{
    ImageBuf final_image = differential_composite(photo, r.I_aug, r.I_naug, r.M);
    EXPECT_FALSE(final_image.has_error()) << final_image.geterror();
    const auto f = pixels(final_image), ph = pixels(photo);
    const int nch = photo.nchannels();
    const auto alpha = pass_channel(r.passes, "droplets.A");
    double worst = 0;
    for (int c = 0; c < 3; ++c) {
        const char rgb = "RGB"[c];
        const std::string d = std::string("droplets.") + rgb, l = std::string("relight.") + rgb,
                          e = std::string("delta.") + rgb;
        const auto D = pass_channel(r.passes, d.c_str()), L = pass_channel(r.passes, l.c_str()),
                   E = pass_channel(r.passes, e.c_str());
        for (size_t i = 0; i < D.size(); ++i) {
            const float rebuilt = D[i] + (1.0f - alpha[i]) * (ph[i * nch + c] * L[i] + E[i]);
            worst = std::max(worst, std::fabs(double(rebuilt) - f[i * nch + c]));
        }
    }
    return worst;
}

} // namespace

// The id layer against the meshes: every pixel with id k lies on the projection
// of input mesh k − 1 (oracle: the convex hull of its projected vertices — a cap
// is convex — within the half-diagonal of a pixel, since a sample anywhere in
// the pixel may have met it), every pixel with coverage has an id, and a pixel
// well inside one projection has that droplet's id. An empty mesh at index 1
// is skipped: the ids are input indices + 1 (1, 3, 4), as dfx:droplet_ids lists.
TEST(DropletRenderPasses, IdLayerMarksEachDropletsProjection)
{
    PlaneScene sc(96, 72);
    MeshList drops;
    const double at[3][2] = { { 24, 30 }, { 60, 24 }, { 50, 54 } };
    const float radius[3] = { 0.012f, 0.016f, 0.010f };
    for (int k = 0; k < 3; ++k) {
        const V3f c = sc.plane_point(at[k][0], at[k][1]);
        drops.push_back(make_cap(c.x, c.z, sc.plane_y, radius[k], 70.0f));
        drops.back().name = std::string("drop \"") + char('a' + k) + "\"";
        if (k == 0)
            drops.emplace_back(); // empty: skipped with a warning
    }
    DropletRenderSettings s;
    s.make_passes = true;
    s.spp = 4;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s))
        << r.geterror(false);
    const auto id = pass_channel(r.passes, "id"), M = pixels(r.M);
    const Camera cam = sc.camera();
    std::vector<std::vector<Imath::V2d>> projected(drops.size());
    for (size_t j = 0; j < drops.size(); ++j) {
        for (const V3f& p : drops[j].positions) {
            double px = 0, py = 0;
            ASSERT_TRUE(cam.project(Imath::V3d(p.x, p.y, p.z), px, py));
            projected[j].emplace_back(px, py);
        }
        if (!projected[j].empty())
            projected[j] = convex_hull(projected[j]);
    }
    const double half_diagonal = std::sqrt(0.5) + 1e-3;
    size_t counts[5] = { 0, 0, 0, 0, 0 };
    for (int y = 0; y < 72; ++y)
        for (int x = 0; x < 96; ++x) {
            const size_t i = size_t(y) * 96 + x;
            const float k = id[i];
            ASSERT_EQ(k, std::floor(k)) << x << "," << y;
            ASSERT_TRUE(k == 0 || k == 1 || k == 3 || k == 4) << k << " at " << x << "," << y;
            ++counts[int(k)];
            EXPECT_EQ(k > 0, M[i] > 0) << x << "," << y;
            const Imath::V2d centre(x + 0.5, y + 0.5);
            if (k > 0) {
                EXPECT_LE(distance_to_polygon(projected[size_t(k) - 1], centre), half_diagonal)
                    << "id " << k << " at " << x << "," << y;
            }
            for (size_t j = 0; j < drops.size(); ++j) {
                if (projected[j].empty() || distance_to_polygon(projected[j], centre) > 0.0)
                    continue;
                // The whole pixel inside: every sample meets it.
                bool deep = true;
                for (int cx = 0; cx <= 1 && deep; ++cx)
                    for (int cy = 0; cy <= 1 && deep; ++cy)
                        deep = distance_to_polygon(projected[j], Imath::V2d(x + cx, y + cy)) == 0.0;
                if (deep) {
                    EXPECT_EQ(k, float(j + 1)) << x << "," << y;
                }
            }
        }
    EXPECT_GT(counts[1], 20u);
    EXPECT_GT(counts[3], 20u);
    EXPECT_GT(counts[4], 20u);
    // dfx:droplet_ids: each id with its mesh index, name and bounding-box centre.
    const std::string ids = r.passes.spec().get_string_attribute("dfx:droplet_ids");
    for (int j : { 0, 2, 3 }) {
        const std::string head = OIIO::Strutil::fmt::format(
            "{{\"id\": {}, \"mesh\": {}, \"name\": \"drop \\\"{}\\\"\", "
            "\"centre\": [",
            j + 1, j, char('a' + (j == 0 ? 0 : j - 1)));
        const size_t at_head = ids.find(head);
        ASSERT_NE(at_head, std::string::npos) << head << " in " << ids;
        float cx = 0, cy = 0, cz = 0;
        ASSERT_EQ(3, std::sscanf(ids.c_str() + at_head + head.size(), "%f, %f, %f", &cx, &cy, &cz));
        Imath::Box3f box;
        for (const V3f& p : drops[size_t(j)].positions)
            box.extendBy(p);
        const V3f centre = box.center();
        EXPECT_NEAR(cx, centre.x, 1e-6);
        EXPECT_NEAR(cy, centre.y, 1e-6);
        EXPECT_NEAR(cz, centre.z, 1e-6);
    }
    EXPECT_EQ(ids.find("\"mesh\": 1,"), std::string::npos) << "the empty mesh has no id";
}

// The passes rebuild the composite (oracle: DifferentialComposite on the same
// render) to float rounding, pinhole, with dispersion and through a thin lens;
// and relight is the light ratio: in full shadow, with the sky change and
// caustics off, (a/π)·E_sky / ((a/π)(E_sun·n·l + E_sky)) = π·L / (E_sun·n·l + π·L)
// per channel (closed form), and delta ≈ 0 where I_naug reproduces the photo.
TEST(DropletRenderPasses, PassesRebuildTheCompositeAndRelightIsTheLightRatio)
{
    PlaneScene sc(96, 72);
    const V3f c = sc.plane_point(48, 36);
    // A resting cap and a ball of water above the leaf, whose shadow lies apart.
    MeshList drops = { make_cap(c.x - 0.03f, c.z, sc.plane_y, 0.015f, 75.0f),
        make_sphere(c + V3f(0.02f, 0.016f, 0), 0.01f, 24, 48) };
    DropletRenderSettings s;
    s.make_passes = true;
    s.spp = 4;
    for (int variant = 0; variant < 3; ++variant) {
        DropletRenderSettings v = s;
        v.dispersion = variant == 1;
        if (variant == 2)
            v.aperture = 0.004f, v.focus = 0.35f;
        DropletRenderResult r;
        ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, v))
            << r.geterror(false);
        EXPECT_LT(passes_rebuild_error(r, sc.photo), 1e-5) << "variant " << variant;
    }
    s.env_occlusion = false;
    s.caustics = false;
    DropletRenderResult r;
    ASSERT_TRUE(droplet_render(r, sc.photo, sc.proxy, sc.solve, sc.env, drops, s));
    EXPECT_LT(passes_rebuild_error(r, sc.photo), 1e-5);
    const auto shadow = pass_channel(r.passes, "shadow.Y"), M = pixels(r.M);
    size_t in_shadow = 0;
    const float ndotl = sc.sundir.y;
    for (int ch = 0; ch < 3; ++ch) {
        const std::string l = std::string("relight.") + "RGB"[ch],
                          d = std::string("delta.") + "RGB"[ch];
        const auto relight = pass_channel(r.passes, l.c_str()),
                   delta = pass_channel(r.passes, d.c_str());
        const float L = sc.sky_radiance[ch];
        const float expected = float(k_pi) * L / (sc.esun[ch] * ndotl + float(k_pi) * L);
        for (size_t i = 0; i < shadow.size(); ++i) {
            EXPECT_NEAR(delta[i], 0.0f, 1e-5f) << i;
            if (shadow[i] == 1.0f && M[i] == 0.0f) {
                EXPECT_NEAR(relight[i], expected, 1e-5f) << i;
                in_shadow += ch == 0;
            }
        }
    }
    EXPECT_GE(in_shadow, 10u) << "the test needs pixels in full shadow";
}
