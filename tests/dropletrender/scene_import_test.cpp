// SPDX-License-Identifier: Apache-2.0
// Scenes from other tools (issue 14) through DropletRender:
//  - a sphere read from an OBJ file (Open Asset Import) renders as the same
//    sphere made in code: the oracle is the in-code mesh's own render;
//  - a camera placed in a scene (dfx:world_from_camera on the proxy, meshes,
//    sundir= and the panorama in the scene's world) renders as the same scene
//    built in DropletFX's camera-centred world;
//  - env_yaw follows the lat-long convention of docs/design.md §1, and at 90°
//    reads a panorama as Cycles' equirect world does (Blender's formula,
//    docs/design.md §11).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <OpenImageIO/imagebufalgo.h>

#include "droplet_render.h"
#include "environment.h"
#include "render_scenes.h"
#include <dfx/camera.h>
#include <dfx/mesh.h>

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

struct Difference {
    double max = 0, mean = 0;
};

Difference
difference(const ImageBuf& a, const ImageBuf& b)
{
    const auto pa = pixels(a), pb = pixels(b);
    Difference d;
    EXPECT_EQ(pa.size(), pb.size());
    for (size_t i = 0; i < pa.size() && i < pb.size(); ++i) {
        const double e = std::fabs(double(pa[i]) - pb[i]);
        d.max = std::max(d.max, e);
        d.mean += e;
    }
    d.mean /= std::max<size_t>(1, pa.size());
    return d;
}

/// A droplet on a floor under a sun and a sky that varies in every direction
/// (so a wrong yaw or sign would show), the camera pitched and rolled.
struct FloorScene {
    TestCamera tc;
    ImageBuf photo, proxy, solve, env;
    V3f sundir { 0.35f, 1.0f, 0.3f };
    TriangleMesh sphere;
    FloorScene()
    {
        tc.width = 64, tc.height = 48, tc.hfov = 40, tc.pitch = -12, tc.roll = 4;
        photo = ImageBuf(OIIO::ImageSpec(tc.width, tc.height, 3, OIIO::TypeFloat));
        const float grey[3] = { 0.3f, 0.25f, 0.2f };
        OIIO::ImageBufAlgo::fill(photo, grey);
        proxy = make_plane_proxy(tc, V3f(0, -0.12f, 0), V3f(0, 1, 0));
        solve = make_solve(
            tc, [](int x, int) { return V3f(0.4f + 0.004f * x, 0.35f, 0.3f); },
            V3f(2.5f, 2.4f, 2.2f), sundir, V3f(0.3f, 0.35f, 0.45f));
        env = make_panorama(256, 128, [](const V3f& d) {
            return V3f(0.4f + 0.3f * d.x, 0.5f + 0.2f * d.y, 0.45f + 0.35f * d.z);
        });
        sphere = make_sphere(V3f(0.03f, -0.06f, -0.55f), 0.06f, 32, 64);
    }
    DropletRenderSettings settings() const
    {
        DropletRenderSettings s;
        s.spp = 4;
        s.sky = RenderSky::Sh; // the panorama lights the scene, so its yaw matters
        return s;
    }
};

std::string
temp_file(const std::string& name)
{
    return (std::filesystem::temp_directory_path()
        / ("dfx_scene_import_" + std::to_string(::getpid()) + "_" + name))
        .string();
}

} // namespace

TEST(SceneImport, ObjSphereRendersAsTheSphereMadeInCode)
{
    // Oracle: the same sphere made in code and rendered with the same inputs.
    // The OBJ holds each float with 9 significant digits (%.9g), which names
    // every float exactly; Open Asset Import's fast_atof may round the last
    // bit differently, so positions must agree within 1 ulp (|Δp| ≤ 2^-23·|p|,
    // ~7e-8 m here; measured: 0 ulp). The reader renormalises the normals in
    // float, which moves them by ~1 ulp (6e-8). Such changes move a hit or a
    // shading normal far below a pixel (0.7 mm at the droplet), so the renders
    // must agree to float round-off: max |Δ| ≤ 1e-5 and mean ≤ 1e-7 of
    // radiance ~0.5 (a flipped Russian-roulette or sampling decision would be
    // > 1e-3 in a pixel). Measured: max 6.0e-6, mean 1.3e-9, M identical.
    FloorScene sc;
    const std::string path = temp_file("sphere.obj");
    FILE* f = std::fopen(path.c_str(), "w");
    ASSERT_TRUE(f);
    std::fprintf(f, "o sphere\n");
    for (const V3f& p : sc.sphere.positions)
        std::fprintf(f, "v %.9g %.9g %.9g\n", p.x, p.y, p.z);
    for (const V3f& n : sc.sphere.normals)
        std::fprintf(f, "vn %.9g %.9g %.9g\n", n.x, n.y, n.z);
    for (const Imath::V3i& t : sc.sphere.triangles)
        std::fprintf(f, "f %d//%d %d//%d %d//%d\n", t[0] + 1, t[0] + 1, t[1] + 1, t[1] + 1,
            t[2] + 1, t[2] + 1);
    std::fclose(f);
    MeshList read;
    std::string why;
    ASSERT_TRUE(read_meshes(path, read, &why)) << why;
    std::filesystem::remove(path);
    ASSERT_EQ(read.size(), 1u);
    ASSERT_EQ(read[0].positions.size(), sc.sphere.positions.size());
    ASSERT_EQ(read[0].triangles.size(), sc.sphere.triangles.size());
    ASSERT_EQ(read[0].normals.size(), sc.sphere.normals.size());
    // Same triangles (by their corner positions), within 1 ulp.
    double worst_ulps = 0;
    for (size_t k = 0; k < read[0].triangles.size(); ++k)
        for (int j = 0; j < 3; ++j) {
            const V3f a = sc.sphere.positions[size_t(sc.sphere.triangles[k][j])];
            const V3f b = read[0].positions[size_t(read[0].triangles[k][j])];
            for (int c = 0; c < 3; ++c)
                if (a[c] != b[c])
                    worst_ulps = std::max(worst_ulps,
                        std::fabs(double(a[c]) - b[c])
                            / (std::ldexp(1.0, -23) * std::max(1e-30f, std::fabs(a[c]))));
        }
    EXPECT_LE(worst_ulps, 1.0);

    const DropletRenderResult code
        = droplet_render(sc.photo, sc.proxy, sc.solve, sc.env, { sc.sphere }, sc.settings());
    const DropletRenderResult file
        = droplet_render(sc.photo, sc.proxy, sc.solve, sc.env, read, sc.settings());
    ASSERT_FALSE(code.has_error()) << code.geterror(false);
    ASSERT_FALSE(file.has_error()) << file.geterror(false);
    const Difference aug = difference(code.I_aug, file.I_aug), m = difference(code.M, file.M);
    std::printf("OBJ vs code sphere: positions within %.2f ulp; I_aug max %.3g mean %.3g, M max "
                "%.3g\n",
        worst_ulps, aug.max, aug.mean, m.max);
    EXPECT_LE(aug.max, 1e-5);
    EXPECT_LE(aug.mean, 1e-7);
    EXPECT_LE(m.max, 1e-5);
    // The droplet is really there (the comparison is not of two empty renders).
    const auto M = pixels(code.M);
    EXPECT_GT(std::count_if(M.begin(), M.end(), [](float a) { return a > 0.99f; }), 40);
}

TEST(SceneImport, PosedCameraRendersAsTheSceneInDropletFXsWorld)
{
    // Oracle: the scene built directly in DropletFX's camera-centred world.
    // The posed copy moves the camera to `position` and turns it by yaw (the
    // proxy's pitch and roll unchanged), and gives the meshes, sundir= and the
    // panorama in that scene's world (the panorama turned by the same yaw,
    // env_yaw = yaw). The renderer moves them back; the vertices go through
    // two float transforms (~1e-7 relative), hence the round-off tolerance of
    // the test above.
    FloorScene sc;
    CameraPose pose;
    pose.yaw_degrees = 35, pose.pitch_degrees = sc.tc.pitch, pose.roll_degrees = sc.tc.roll;
    pose.position = Imath::V3d(1.5, 0.4, -2.0);
    ImageBuf posed_proxy;
    posed_proxy.copy(sc.proxy);
    set_pose_metadata(posed_proxy.specmod(), world_from_camera(pose));
    MeshList scene_drops = { sc.sphere };
    transform_meshes(scene_drops, pose.scene_from_dfx());
    const Imath::V3d sun_scene
        = apply(pose.scene_from_dfx_rotation(), Imath::V3d(sc.sundir.normalized()));

    DropletRenderSettings direct = sc.settings();
    direct.sundir = sc.sundir.normalized();
    DropletRenderSettings posed = sc.settings();
    posed.sundir = V3f(sun_scene);
    posed.env_yaw = float(pose.yaw_degrees);
    const DropletRenderResult a
        = droplet_render(sc.photo, sc.proxy, sc.solve, sc.env, { sc.sphere }, direct);
    const DropletRenderResult b
        = droplet_render(sc.photo, posed_proxy, sc.solve, sc.env, scene_drops, posed);
    ASSERT_FALSE(a.has_error()) << a.geterror(false);
    ASSERT_FALSE(b.has_error()) << b.geterror(false);
    const Difference aug = difference(a.I_aug, b.I_aug), naug = difference(a.I_naug, b.I_naug);
    std::printf("posed vs direct: I_aug max %.3g mean %.3g; I_naug max %.3g\n", aug.max, aug.mean,
        naug.max);
    EXPECT_LE(aug.max, 1e-4);
    EXPECT_LE(aug.mean, 1e-6);
    EXPECT_LE(naug.max, 1e-5);
    // Control: without the yaw on the panorama the droplet refracts another
    // part of the sky (the floor faces +Y, whose irradiance a yaw keeps).
    posed.env_yaw = 0;
    const DropletRenderResult c
        = droplet_render(sc.photo, posed_proxy, sc.solve, sc.env, scene_drops, posed);
    ASSERT_FALSE(c.has_error()) << c.geterror(false);
    const double control = difference(a.I_aug, c.I_aug).max;
    std::printf("control (env_yaw 0): I_aug max %.3g\n", control);
    EXPECT_GT(control, 1e-2);
}

TEST(SceneImport, PoseThatDisagreesWithPitchAndRollIsAnError)
{
    FloorScene sc;
    CameraPose pose;
    pose.yaw_degrees = 10, pose.pitch_degrees = sc.tc.pitch + 5, pose.roll_degrees = sc.tc.roll;
    ImageBuf proxy;
    proxy.copy(sc.proxy);
    set_pose_metadata(proxy.specmod(), world_from_camera(pose));
    const DropletRenderResult r
        = droplet_render(sc.photo, proxy, sc.solve, sc.env, { sc.sphere }, sc.settings());
    ASSERT_TRUE(r.has_error());
    EXPECT_NE(r.geterror(false).find("disagree with dfx:world_from_camera"), std::string::npos)
        << r.geterror(false);
}

TEST(SceneImport, EnvYawTurnsThePanoramaAndNinetyDegreesIsCyclesEquirect)
{
    // A panorama whose texels hold their own coordinates (R = s, G = t): a
    // lookup returns the (s, t) it read, exact under bilinear interpolation
    // away from the seam and the poles.
    const int W = 512, H = 256;
    ImageBuf pano(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float px[3] = { (x + 0.5f) / W, (y + 0.5f) / H, 0.5f };
            pano.setpixel(x, y, px, 3);
        }
    render::EnvironmentMap env;
    std::string why;
    ASSERT_TRUE(env.load(pano, &why)) << why;
    // Sign (docs/design.md §1): with env_yaw = a, the texel seen towards +Z
    // without yaw (the centre, s = t = 0.5) is seen towards R_y(a)·(+Z) =
    // (sin a, 0, cos a).
    const double a = 30 * k_pi / 180;
    env.set_yaw(a);
    const V3f centre = env.lookup(V3f(float(std::sin(a)), 0, float(std::cos(a))));
    EXPECT_NEAR(centre.x, 0.5, 1e-5);
    EXPECT_NEAR(centre.y, 0.5, 1e-5);
    // Blender: a Cycles world of the same file reads, for a Z-up direction b,
    // u = 0.5 − atan2(b.y, b.x)/2π and (from the top) t = acos(b.z)/π. DropletFX
    // sees b as (b.x, b.z, −b.y) (frame=zup); with env_yaw = 90 it must read the
    // same texel.
    env.set_yaw(0.5 * k_pi);
    int checked = 0;
    for (int i = 0; i < 200; ++i) {
        const double phi = 2 * k_pi * (i * 0.618034 - std::floor(i * 0.618034));
        const double z = -0.9 + 1.8 * ((i * 0.414214) - std::floor(i * 0.414214));
        const double r = std::sqrt(1 - z * z);
        const Imath::V3d b(r * std::cos(phi), r * std::sin(phi), z);
        double u = 0.5 - std::atan2(b.y, b.x) / (2 * k_pi);
        const double t = std::acos(b.z) / k_pi;
        if (u < 0.02 || u > 0.98)
            continue; // the seam: bilinear wraps there
        const V3f got = env.lookup(V3f(float(b.x), float(b.z), float(-b.y)));
        EXPECT_NEAR(got.x, u, 2e-5) << "direction " << b.x << " " << b.y << " " << b.z;
        EXPECT_NEAR(got.y, t, 2e-5) << "direction " << b.x << " " << b.y << " " << b.z;
        ++checked;
    }
    EXPECT_GT(checked, 150);
}
