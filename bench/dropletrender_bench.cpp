// SPDX-License-Identifier: Apache-2.0
// DropletRender benchmarks (issue 5 §8) and the scenes of the Cycles
// comparison (scripts/compare_cycles.sh).
//
//   bench_dropletrender                      Google Benchmark figures and ratios:
//     - tracer rays/s (every Embree query of a render) vs raw rtcIntersect1 on
//       the same scene (camera rays and random rays), target ≥ 50 %;
//     - 1920×1080 plane with 300 resting + 20 hanging droplets at default
//       quality: time and peak memory (target ≤ 20 s, ≤ 2 GiB).
//   bench_dropletrender --scene=a|b --spp=N --out=FILE.exr [--caustics=0|1]
//                       [--mesh-out=FILE.txt] [--focus=M --aperture=M]
//     renders comparison scene (a) water sphere in a panorama or (b) a resting
//     droplet on a diffuse plane under a sun plus the panorama, and can write
//     the droplet mesh in Blender's frame for scripts/blender/render_*.py;
//     --focus/--aperture: a thin lens (focus distance along the view axis,
//     lens radius, metres) as in scripts/compare_cycles_dof.sh.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <thread>

#include <sys/resource.h>

#include <embree3/rtcore.h>
#include <OpenImageIO/imagebufalgo.h>

#include "bench_util.h"
#include "droplet_render.h"
#include "sh_rescale.h"
#include "../tests/dropletrender/render_scenes.h"

using namespace dfx;
using namespace dfx::testing;
using Imath::V3f;
using OIIO::ImageBuf;

namespace {

std::string
source_dir()
{
#ifdef DFX_SOURCE_DIR
    return DFX_SOURCE_DIR;
#else
    const char* s = std::getenv("DFX_SOURCE_DIR");
    return s ? s : ".";
#endif
}

ImageBuf
load_panorama(const std::string& name)
{
    ImageBuf in(source_dir() + "/samples/panoramas/" + name);
    ImageBuf out;
    out.copy(in, OIIO::TypeFloat);
    return out;
}

/// The metadata SHRescale gives a panorama (μ = 1): its 9 SH coefficients and
/// the sun + sky split with the operator's defaults (texels over 5× the mean
/// luminance, 6° cells, at most 256 lights), for sky=sh.
void
add_split_metadata(ImageBuf& pano)
{
    // SHRescale clamps a panorama's negative texels (courtyard.exr has some) first.
    OIIO::ImageBufAlgo::max(pano, pano, 0.0f);
    ShProjection projection;
    LightExtraction extraction;
    extraction.threshold = 5;
    std::string error;
    if (!sh_project(pano, projection, &error, Imath::V3d(0, 1, 0), 0, 0, extraction)) {
        std::fprintf(stderr, "SH projection failed: %s\n", error.c_str());
        return;
    }
    std::vector<float> sh9, residual, dirs, power;
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c) {
            sh9.push_back(float(projection.coeffs[k][c]));
            residual.push_back(float(projection.residual[k][c]));
        }
    for (const DirectionalLight& l : projection.lights)
        for (int c = 0; c < 3; ++c) {
            dirs.push_back(float(l.dir[c]));
            power.push_back(float(l.power[c]));
        }
    OIIO::ImageSpec& spec = pano.specmod();
    set_float_array(spec, "dfx:sh9", sh9);
    set_float_array(spec, "dfx:sh9_residual", residual);
    spec.attribute("dfx:bright_lights", int(projection.lights.size()));
    if (!projection.lights.empty()) {
        set_float_array(spec, "dfx:bright_light_dirs", dirs);
        set_float_array(spec, "dfx:bright_light_power", power);
    }
}

// --- The comparison scenes (the Blender scripts rebuild exactly these) -------------
struct ComparisonScene {
    TestCamera tc;
    ImageBuf photo, proxy, solve, env;
    MeshList drops;
};

/// (a) A water sphere, radius 0.12 m at (0, 0, −0.5), camera hfov 40°, in
/// courtyard.exr; the "photo" is the panorama seen by the camera (box filter).
ComparisonScene
scene_a(int width, int height)
{
    ComparisonScene s;
    s.tc.width = width, s.tc.height = height, s.tc.hfov = 40;
    s.env = load_panorama("courtyard.exr");
    s.proxy = make_plane_proxy(s.tc, V3f(0, 0, -5), V3f(0, 0, 1), false);
    s.solve = make_solve(
        s.tc, [](int, int) { return V3f(0); }, V3f(0), V3f(0, 1, 0));
    s.drops.push_back(make_sphere(V3f(0, 0, -0.5f), 0.12f, 128, 256));
    // Background: the panorama through each pixel, 8×8 box-filtered samples.
    const OIIO::ImageSpec& es = s.env.spec();
    std::vector<float> pano(size_t(es.width) * es.height * 3);
    s.env.get_pixels(s.env.roi(), OIIO::TypeFloat, pano.data());
    s.photo.reset(OIIO::ImageSpec(width, height, 3, OIIO::TypeFloat));
    const Camera cam = s.tc.camera();
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            double acc[3] = { 0, 0, 0 };
            for (int j = 0; j < 8; ++j)
                for (int i = 0; i < 8; ++i) {
                    const Imath::V3d d = cam.ray_direction(x + (i + 0.5) / 8, y + (j + 0.5) / 8);
                    const Imath::V2d st = latlong_from_direction(d);
                    // bilinear, as the renderer
                    const double fx = st.x * es.width - 0.5, fy = st.y * es.height - 0.5;
                    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
                    const double wx = fx - x0, wy = fy - y0;
                    for (int dy = 0; dy < 2; ++dy)
                        for (int dx = 0; dx < 2; ++dx) {
                            const int xx = ((x0 + dx) % es.width + es.width) % es.width;
                            const int yy = std::clamp(y0 + dy, 0, es.height - 1);
                            const double w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
                            for (int c = 0; c < 3; ++c)
                                acc[c] += w * pano[3 * (size_t(yy) * es.width + xx) + c];
                        }
                }
            const float px[3] = { float(acc[0] / 64), float(acc[1] / 64), float(acc[2] / 64) };
            s.photo.setpixel(x, y, px, 3);
        }
    return s;
}

/// (b) A resting cap (base radius 3 cm, contact angle 75°) at (0, −0.25, −0.357)
/// on the diffuse plane y = −0.25 (albedo 0.5), camera pitch −35°, sun E = 3
/// from (−0.6, 0.7, 0.3), angular diameter 0.53°, courtyard.exr.
ComparisonScene
scene_b(int width, int height)
{
    ComparisonScene s;
    s.tc.width = width, s.tc.height = height, s.tc.hfov = 40, s.tc.pitch = -35;
    s.env = load_panorama("courtyard.exr");
    add_split_metadata(s.env);
    s.proxy = make_plane_proxy(s.tc, V3f(0, -0.25f, 0), V3f(0, 1, 0));
    s.solve = make_solve(
        s.tc, [](int, int) { return V3f(0.5f); }, V3f(3.0f), V3f(-0.6f, 0.7f, 0.3f));
    s.photo.reset(OIIO::ImageSpec(width, height, 3, OIIO::TypeFloat), OIIO::InitializePixels::Yes);
    s.drops.push_back(make_cap(0.0f, -0.357f, -0.25f, 0.03f, 75.0f, 48, 144));
    return s;
}

/// (c) A water hemisphere (base radius 3 cm, contact angle 90°) at
/// (0, −0.25, −0.357) on the diffuse plane y = −0.25 (albedo 0.5), camera
/// pitch −35°, sun E = 3 from (−0.6, 0.7, 0.3), angular diameter 0.53°, under
/// a uniform sky of radiance L = (0.30, 0.35, 0.45): the solve carries
/// dfx:Lenv = L, so the renderer's sky is exact (sky=solve) and the scene
/// isolates the light under and around the water.
ComparisonScene
scene_c(int width, int height, float sun_scale = 1, float sky_scale = 1)
{
    ComparisonScene s;
    s.tc.width = width, s.tc.height = height, s.tc.hfov = 40, s.tc.pitch = -35;
    const V3f L = sky_scale * V3f(0.30f, 0.35f, 0.45f);
    s.env = make_panorama(512, 256, [L](const V3f&) { return L; });
    s.proxy = make_plane_proxy(s.tc, V3f(0, -0.25f, 0), V3f(0, 1, 0));
    s.solve = make_solve(
        s.tc, [](int, int) { return V3f(0.5f); }, V3f(3.0f * sun_scale), V3f(-0.6f, 0.7f, 0.3f), L);
    s.photo.reset(OIIO::ImageSpec(width, height, 3, OIIO::TypeFloat), OIIO::InitializePixels::Yes);
    s.drops.push_back(make_cap(0.0f, -0.357f, -0.25f, 0.03f, 90.0f, 48, 144));
    return s;
}

/// Write a mesh in Blender's frame: our (x, y, z) is Blender's (z, x, y)
/// (the same lat-long texel, docs/design.md), one "v x y z" / "f a b c" per
/// line. The base (contact vertices) is lowered by `base_drop` metres so that
/// in Cycles the plane cuts the water just above it: the leaf under the
/// droplet is then inside the water (wet contact), not under an air gap.
bool
write_blender_mesh(const TriangleMesh& m, const std::string& path, float base_drop = 1e-4f)
{
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f)
        return false;
    std::vector<uint8_t> contact(m.positions.size(), 0);
    for (int v : m.contact_vertices)
        if (v >= 0 && size_t(v) < contact.size())
            contact[size_t(v)] = 1;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        const V3f p = m.positions[i] - V3f(0, contact[i] ? base_drop : 0.0f, 0);
        std::fprintf(f, "v %.9g %.9g %.9g\n", p.z, p.x, p.y);
    }
    for (const auto& t : m.triangles)
        std::fprintf(f, "f %d %d %d\n", t.x, t.y, t.z);
    std::fclose(f);
    return true;
}

ComparisonScene scene_many(int width, int height, int resting, int hanging);

int
render_scene_main(int argc, char** argv)
{
    std::string scene = "a", out = "scene.exr", mesh_out;
    int spp = 16, width = 160, height = 120, resting = 300, hanging = 20, env_rays = -1,
        env_step = -1;
    float adaptive = -1, margin = -1;
    unsigned seed = 0;
    int depth = -1;
    float sun_scale = 1, sky_scale = 1; // scene c: scale the sun / the sky
    float sun_diameter = -1, photons = -1, caustic_radius = -1;
    float focus = -1, aperture = -1; // thin lens: focus distance, lens radius (metres)
    int env_filter = -1, water_rays = -1, threads = 0, backplate = -1;
    bool caustics = true, glints = true, env_occlusion = true, shadows = true;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        auto value = [&](const char* key) -> const char* {
            const size_t n = std::strlen(key);
            return a.compare(0, n, key) == 0 ? a.c_str() + n : nullptr;
        };
        if (const char* v = value("--scene="))
            scene = v;
        else if (const char* v = value("--spp="))
            spp = std::atoi(v);
        else if (const char* v = value("--out="))
            out = v;
        else if (const char* v = value("--mesh-out="))
            mesh_out = v;
        else if (const char* v = value("--caustics="))
            caustics = std::atoi(v) != 0;
        else if (const char* v = value("--glints="))
            glints = std::atoi(v) != 0;
        else if (const char* v = value("--env-occlusion="))
            env_occlusion = std::atoi(v) != 0;
        else if (const char* v = value("--res="))
            std::sscanf(v, "%dx%d", &width, &height);
        else if (const char* v = value("--resting="))
            resting = std::atoi(v);
        else if (const char* v = value("--hanging="))
            hanging = std::atoi(v);
        else if (const char* v = value("--shadows="))
            shadows = std::atoi(v) != 0;
        else if (const char* v = value("--env-rays="))
            env_rays = std::atoi(v);
        else if (const char* v = value("--env-step="))
            env_step = std::atoi(v);
        else if (const char* v = value("--adaptive="))
            adaptive = float(std::atof(v));
        else if (const char* v = value("--margin="))
            margin = float(std::atof(v));
        else if (const char* v = value("--env-filter="))
            env_filter = std::atoi(v);
        else if (const char* v = value("--backplate="))
            backplate = std::atoi(v);
        else if (const char* v = value("--water-rays="))
            water_rays = std::atoi(v);
        else if (const char* v = value("--threads="))
            threads = std::atoi(v);
        else if (const char* v = value("--photons="))
            photons = float(std::atof(v));
        else if (const char* v = value("--caustic-radius="))
            caustic_radius = float(std::atof(v));
        else if (const char* v = value("--sun-diameter="))
            sun_diameter = float(std::atof(v));
        else if (const char* v = value("--sun="))
            sun_scale = float(std::atof(v));
        else if (const char* v = value("--sky="))
            sky_scale = float(std::atof(v));
        else if (const char* v = value("--seed="))
            seed = unsigned(std::atoi(v));
        else if (const char* v = value("--depth="))
            depth = std::atoi(v);
        else if (const char* v = value("--focus="))
            focus = float(std::atof(v));
        else if (const char* v = value("--aperture="))
            aperture = float(std::atof(v));
    }
    // many: the 1080p benchmark scene (scaled droplet count) with default settings
    ComparisonScene s = scene == "many" ? scene_many(width, height, resting, hanging)
        : scene == "b"                  ? scene_b(width, height)
        : scene == "c"                  ? scene_c(width, height, sun_scale, sky_scale)
                                        : scene_a(width, height);
    if (!mesh_out.empty() && !write_blender_mesh(s.drops[0], mesh_out)) {
        std::fprintf(stderr, "cannot write %s\n", mesh_out.c_str());
        return 1;
    }
    DropletRenderSettings settings;
    settings.spp = spp;
    settings.caustics = caustics;
    settings.sun_glints = glints && scene != "a";
    settings.env_occlusion = env_occlusion;
    settings.shadows = shadows;
    if (env_rays > 0)
        settings.env_rays = env_rays;
    if (env_step > 0)
        settings.env_step = env_step;
    if (adaptive >= 0)
        settings.adaptive = adaptive;
    if (margin >= 0)
        settings.margin = margin;
    settings.seed = seed;
    if (sun_diameter >= 0)
        settings.sun_diameter = sun_diameter;
    if (photons > 0)
        settings.photons = photons;
    if (env_filter >= 0)
        settings.env_filter = env_filter != 0;
    if (backplate >= 0)
        settings.backplate = backplate != 0;
    if (water_rays > 0)
        settings.water_rays = water_rays;
    if (caustic_radius >= 0)
        settings.caustic_radius = caustic_radius;
    if (depth > 0)
        settings.depth = depth;
    if (focus > 0 && aperture > 0)
        settings.focus = focus, settings.aperture = aperture;
    DropletRenderResult r;
    const auto t0 = std::chrono::steady_clock::now();
    if (!droplet_render(r, s.photo, s.proxy, s.solve, s.env, s.drops, settings, {}, threads)) {
        std::fprintf(stderr, "render failed: %s\n", r.geterror().c_str());
        return 1;
    }
    const double seconds
        = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.I_aug.write(out);
    std::string mask_out = out;
    mask_out.replace(mask_out.size() - 4, 4, "_M.exr");
    r.M.write(mask_out);
    std::printf("scene %s %dx%d spp %d: %.3f s, traced %.1f %%, %zu rays\n", scene.c_str(), width,
        height, spp, seconds, 100 * r.stats.traced_fraction, r.stats.total_rays);
    const double tracing = r.stats.photon_seconds + r.stats.camera_seconds;
    std::printf("  photon pass %.3f s + camera pass %.3f s: %.2f Mray/s while tracing\n",
        r.stats.photon_seconds, r.stats.camera_seconds, r.stats.total_rays / tracing / 1e6);
    std::printf("  %zu photons emitted\n", r.stats.photons_emitted);
    std::printf("  setup %.3f s; photons %zu rays; sky grid %.3f s %zu rays; camera rays %zu; "
                "rest %zu rays\n",
        r.stats.setup_seconds, r.stats.photon_rays, r.stats.sky_grid_seconds, r.stats.sky_grid_rays,
        r.stats.camera_rays, r.stats.total_rays - r.stats.photon_rays - r.stats.sky_grid_rays);
    std::printf("  sky under water: %zu wet pixels x %d paths, %.3f s, %zu rays\n",
        r.stats.wet_pixels, r.stats.water_rays, r.stats.water_seconds, r.stats.water_rays_cast);
    std::printf("  leaf points under water off the map: %zu\n", r.stats.water_fallbacks);
    std::printf("  pixels: camera region %.1f %%, shadow rays %.1f %%\n",
        100.0 * r.stats.camera_region_pixels / (width * height),
        100.0 * r.stats.shadow_region_pixels / (width * height));
    return 0;
}

// --- Benchmarks ------------------------------------------------------------------

struct Timing {
    double seconds = 0;
    size_t rays = 0;
};

/// Raw Embree: the same proxy mesh and droplets, `rtcIntersect1` on
/// (1) the camera rays of every pixel at 4 spp and (2) random rays starting
/// on the proxy towards the upper hemisphere.
Timing
raw_embree(const ComparisonScene& s, bool random_rays)
{
    RTCDevice device = rtcNewDevice(nullptr);
    RTCScene scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
    const OIIO::ImageSpec& ps = s.proxy.spec();
    std::vector<float> px(size_t(ps.width) * ps.height * 7);
    s.proxy.get_pixels(s.proxy.roi(), OIIO::TypeFloat, px.data());
    std::vector<float> verts;
    std::vector<unsigned> index;
    std::vector<int> id(size_t(ps.width) * ps.height, -1);
    for (size_t i = 0; i < id.size(); ++i)
        if (px[7 * i + 6] > 0) {
            id[i] = int(verts.size() / 3);
            verts.insert(verts.end(), { px[7 * i + 3], px[7 * i + 4], px[7 * i + 5] });
        }
    for (int y = 0; y + 1 < ps.height; ++y)
        for (int x = 0; x + 1 < ps.width; ++x) {
            const int a = id[y * ps.width + x], b = id[y * ps.width + x + 1],
                      c = id[(y + 1) * ps.width + x], d = id[(y + 1) * ps.width + x + 1];
            if (a >= 0 && b >= 0 && c >= 0 && d >= 0)
                index.insert(index.end(),
                    { unsigned(a), unsigned(c), unsigned(b), unsigned(b), unsigned(c),
                        unsigned(d) });
        }
    verts.resize(verts.size() + 3);
    auto add = [&](std::vector<float>& v, std::vector<unsigned>& t) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        rtcSetSharedGeometryBuffer(
            g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, v.data(), 0, 12, v.size() / 3 - 1);
        rtcSetSharedGeometryBuffer(
            g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, t.data(), 0, 12, t.size() / 3);
        rtcCommitGeometry(g);
        rtcAttachGeometry(scene, g);
        rtcReleaseGeometry(g);
    };
    if (!index.empty())
        add(verts, index);
    std::vector<std::vector<float>> dv(s.drops.size());
    std::vector<std::vector<unsigned>> di(s.drops.size());
    for (size_t j = 0; j < s.drops.size(); ++j) {
        for (auto& p : s.drops[j].positions)
            dv[j].insert(dv[j].end(), { p.x, p.y, p.z });
        dv[j].resize(dv[j].size() + 3);
        for (auto& t : s.drops[j].triangles)
            di[j].insert(di[j].end(), { unsigned(t.x), unsigned(t.y), unsigned(t.z) });
        add(dv[j], di[j]);
    }
    rtcCommitScene(scene);
    const Camera cam = s.tc.camera();
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0, 1);
    Timing timing;
    size_t hits = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (int y = 0; y < ps.height; ++y)
        for (int x = 0; x < ps.width; ++x)
            for (int k = 0; k < 4; ++k) {
                RTCIntersectContext ctx;
                rtcInitIntersectContext(&ctx);
                RTCRayHit rh {};
                V3f o(0), d;
                if (random_rays) {
                    const size_t i = size_t(y) * ps.width + x;
                    o = V3f(px[7 * i + 3], px[7 * i + 4] + 1e-4f, px[7 * i + 5]);
                    const float z = u(rng), phi = 6.2831853f * u(rng), r = std::sqrt(1 - z * z);
                    d = V3f(r * std::cos(phi), z, r * std::sin(phi));
                } else {
                    const Imath::V3d dd = cam.ray_direction(x + u(rng), y + u(rng));
                    d = V3f(dd.x, dd.y, dd.z);
                }
                rh.ray.org_x = o.x, rh.ray.org_y = o.y, rh.ray.org_z = o.z;
                rh.ray.dir_x = d.x, rh.ray.dir_y = d.y, rh.ray.dir_z = d.z;
                rh.ray.tnear = 0, rh.ray.tfar = 1e30f, rh.ray.mask = ~0u;
                rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                rtcIntersect1(scene, &ctx, &rh);
                hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
                ++timing.rays;
            }
    timing.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    benchmark::DoNotOptimize(hits);
    rtcReleaseScene(scene);
    rtcReleaseDevice(device);
    return timing;
}

/// The droplet-heavy scene: a 1920×1080 plane proxy, 300 resting caps and 20
/// hanging (water balls below the surface line are the same optics), random
/// but fixed placement.
ComparisonScene
scene_many(int width, int height, int resting, int hanging)
{
    ComparisonScene s;
    s.tc.width = width, s.tc.height = height, s.tc.hfov = 40, s.tc.pitch = -35;
    s.env = load_panorama("courtyard.exr");
    s.proxy = make_plane_proxy(s.tc, V3f(0, -0.25f, 0), V3f(0, 1, 0));
    s.solve = make_solve(
        s.tc, [](int x, int y) { return V3f(0.2f + 0.2f * ((x / 40 + y / 40) % 2), 0.5f, 0.1f); },
        V3f(3.0f), V3f(-0.6f, 0.7f, 0.3f));
    s.photo.reset(OIIO::ImageSpec(width, height, 3, OIIO::TypeFloat), OIIO::InitializePixels::Yes);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(0, 1);
    const Camera cam = s.tc.camera();
    auto plane_point = [&](double x, double y) {
        const Imath::V3d d = cam.ray_direction(x, y);
        const double t = -0.25 / d.y;
        return V3f(float(t * d.x), -0.25f, float(t * d.z));
    };
    for (int k = 0; k < resting; ++k) {
        const V3f c = plane_point(width * u(rng), height * (0.05 + 0.9 * u(rng)));
        s.drops.push_back(
            make_cap(c.x, c.z, -0.25f, 0.002f + 0.004f * u(rng), 60 + 30 * u(rng), 16, 48));
    }
    for (int k = 0; k < hanging; ++k) {
        const V3f c = plane_point(width * u(rng), height * u(rng));
        const float r = 0.004f + 0.004f * u(rng);
        s.drops.push_back(make_sphere(c + V3f(0, 0.03f + r, 0), r, 24, 48));
    }
    return s;
}

DropletRenderStats g_stats;

void
BM_TracerRaysPerSecond(benchmark::State& state)
{
    static ComparisonScene s = scene_b(640, 480);
    DropletRenderSettings settings;
    settings.trace_all = true; // the whole image, like the raw loops below
    settings.spp = 4;
    for (auto _ : state) {
        DropletRenderResult r; // one thread, like the raw loops
        droplet_render(r, s.photo, s.proxy, s.solve, s.env, s.drops, settings, {}, 1);
        g_stats = r.stats;
    }
    state.counters["rays"] = double(g_stats.total_rays);
}
BENCHMARK(BM_TracerRaysPerSecond)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true)
    ->Iterations(1);

size_t g_raw_rays[2] = { 0, 0 };
void
BM_RawEmbreeCameraRays(benchmark::State& state)
{
    static ComparisonScene s = scene_b(640, 480);
    for (auto _ : state) {
        const Timing t = raw_embree(s, false);
        g_raw_rays[0] = t.rays;
        state.SetIterationTime(t.seconds);
    }
}
BENCHMARK(BM_RawEmbreeCameraRays)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true)
    ->Iterations(1);

void
BM_RawEmbreeRandomRays(benchmark::State& state)
{
    static ComparisonScene s = scene_b(640, 480);
    for (auto _ : state) {
        const Timing t = raw_embree(s, true);
        g_raw_rays[1] = t.rays;
        state.SetIterationTime(t.seconds);
    }
}
BENCHMARK(BM_RawEmbreeRandomRays)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true)
    ->Iterations(1);

DropletRenderStats g_many_stats;
void
BM_EndToEnd1080p_300Resting20Hanging(benchmark::State& state)
{
    static ComparisonScene s = scene_many(1920, 1080, 300, 20);
    DropletRenderSettings settings; // default quality
    for (auto _ : state) {
        DropletRenderResult r;
        droplet_render(r, s.photo, s.proxy, s.solve, s.env, s.drops, settings);
        g_many_stats = r.stats;
    }
}
BENCHMARK(BM_EndToEnd1080p_300Resting20Hanging)
    ->Unit(benchmark::kSecond)
    ->Repetitions(3)
    ->ReportAggregatesOnly(true)
    ->Iterations(1);

} // namespace

int
main(int argc, char** argv)
{
    for (int i = 1; i < argc; ++i)
        if (std::strncmp(argv[i], "--scene=", 8) == 0)
            return render_scene_main(argc, argv);
    dfx_bench::MedianReporter reporter;
    dfx_bench::run_with_medians(argc, argv, reporter);
    // One thread each: the tracer (every Embree query of a render: camera,
    // Fresnel branches, shadow, sky-light and photon rays, with their shading)
    // against bare rtcIntersect1 loops on the same scene.
    const double tracer = reporter.seconds("BM_TracerRaysPerSecond");
    const double raw_cam = reporter.seconds("BM_RawEmbreeCameraRays");
    const double raw_rand = reporter.seconds("BM_RawEmbreeRandomRays");
    if (tracer > 0 && raw_cam > 0 && raw_rand > 0) {
        const double tracing_rate
            = g_stats.total_rays / (g_stats.photon_seconds + g_stats.camera_seconds);
        const double whole_rate = g_stats.total_rays / tracer;
        const double cam_rate = g_raw_rays[0] / raw_cam, rand_rate = g_raw_rays[1] / raw_rand;
        std::printf("\ntracer, 1 thread: %zu rays; %.2f Mray/s while tracing (photon + camera "
                    "passes), %.2f Mray/s including the scene build\n",
            g_stats.total_rays, tracing_rate / 1e6, whole_rate / 1e6);
        std::printf("raw rtcIntersect1, 1 thread: camera rays %.2f Mray/s, random rays %.2f "
                    "Mray/s\n",
            cam_rate / 1e6, rand_rate / 1e6);
        std::printf("ratio tracer (while tracing) / raw camera = %.0f %%, / raw random = %.0f %%; "
                    "including the build: %.0f %% / %.0f %%\n",
            100 * tracing_rate / cam_rate, 100 * tracing_rate / rand_rate,
            100 * whole_rate / cam_rate, 100 * whole_rate / rand_rate);
    }
    const double many = reporter.seconds("BM_EndToEnd1080p_300Resting20Hanging");
    if (many > 0) {
        struct rusage usage;
        getrusage(RUSAGE_SELF, &usage);
        std::printf("1920x1080, 300 resting + 20 hanging, default quality: %.2f s (median), "
                    "traced %.1f %% of the image, %zu rays; peak RSS of this program %.0f MiB\n",
            many, 100 * g_many_stats.traced_fraction, g_many_stats.total_rays,
            usage.ru_maxrss / 1024.0);
        const DropletRenderStats& t = g_many_stats;
        std::printf("  its last run: set-up %.2f s, photons %.2f s, camera pass %.2f s (of which "
                    "sky-light grid %.2f s), sky-under-water map %.2f s\n",
            t.setup_seconds, t.photon_seconds, t.camera_seconds, t.sky_grid_seconds,
            t.water_seconds);
    }
    return 0;
}
