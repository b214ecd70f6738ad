// SPDX-License-Identifier: Apache-2.0
// The renderer's internals, shared by its source files (plugins/dropletrender/
// README.md, "The maths", says what each part computes):
//   scene.cpp      set-up: inputs, the proxy mesh, the droplets, the Embree scenes
//   paths.cpp      water paths: queries, Fresnel splitting, the leaf seen through
//                  the water, the sun disc and the panorama at a ray's footprint
//   photons.cpp    sun photons through the droplets and the caustic's density
//   water.cpp      the map of the light under water (sky, the surface's trapping)
//   sky_light.cpp  the change of sky light near the droplets
//   footprint.cpp  which pixels a droplet can change, and how
//   camera_pass.cpp  the pixels: I_naug, the camera samples, the outputs
//   passes.cpp     the compositor passes that rebuild the composite, droplet ids
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <memory>

#include <tbb/enumerable_thread_specific.h>

#include <dfx/backplate.h>
#include <dfx/camera.h>
#include <dfx/optics.h>
#include <dfx/raytrace.h>
#include <dfx/sampling.h>
#include <dfx/sh9.h>

#include "droplet_render.h"
#include "environment.h"

namespace dfx::render {

using OIIO::ImageBuf;
using OIIO::ImageSpec;

constexpr unsigned k_proxy_geom = 0; // geometry id of the proxy; droplet j is 1 + j
constexpr float k_inf = rt::k_ray_inf;
using rt::Hit;
using rt::offset_ray_origin;

inline V3f
cw_mul(const V3f& a, const V3f& b)
{
    return V3f(a.x * b.x, a.y * b.y, a.z * b.z);
}

inline V3f
load3(const float* p)
{
    return V3f(p[0], p[1], p[2]);
}

inline bool
finite3(const V3f& v)
{
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

/// The proxy shading of docs/design.md §1, one expression for I_naug and I_aug so
/// that an unchanged sample equals the I_naug pixel bit for bit:
///   (a/π)·(E_sun·(n·l)·s + E_c + E_env + ΔE_env) + k·(n·h)^α·s·E_sun
inline V3f
shade_proxy(const V3f& albedo, float k_spec, float n_dot_l, float n_dot_h_pow, const V3f& e_sun,
    float visibility, const V3f& e_caustic, const V3f& e_env, const V3f& e_env_delta)
{
    const V3f irradiance = e_sun * (n_dot_l * visibility) + e_caustic + e_env + e_env_delta;
    return cw_mul(albedo, irradiance) * (1.0f / k_pi_f)
        + e_sun * (k_spec * n_dot_h_pow * visibility);
}

struct DropletGeometry {
    std::vector<float> positions; // xyz, padded by one vertex for Embree's 16-byte loads
    std::vector<float> normals;
    std::vector<uint32_t> indices;
    std::vector<uint8_t> is_base; // per triangle: all three vertices on the contact surface
    V3f box_min, box_max;
    double screen_x0 = 1e30, screen_y0 = 1e30, screen_x1 = -1e30, screen_y1 = -1e30; // pixels
    double base_x0 = 1e30, base_y0 = 1e30, base_x1 = -1e30, base_y1 = -1e30; // its base's box
    bool behind = false; // some vertex is behind the camera (no screen box)
    size_t vertex_count = 0;
    int source_index = 0; // index in the input MeshList
    std::string name; // the input mesh's name
};

/// The per-pixel results the passes are made of (row-major, width × height;
/// photo / aug / naug have nch channels, the first three RGB). A null
/// pointer is 0 everywhere (the identity render has no droplets).
struct PassSources {
    int width = 0, height = 0, nch = 3;
    const float *photo = nullptr, *aug = nullptr, *naug = nullptr;
    const float* coverage = nullptr; ///< M
    const V3f* droplets = nullptr; ///< premultiplied droplet radiance
    const float* shadow = nullptr; ///< sun fraction blocked
    const V3f* caustic = nullptr; ///< caustic radiance on the proxy
    const uint32_t* droplet_id = nullptr; ///< input mesh index + 1, 0: none
};

/// Under this I_naug value a channel has no light ratio: relight = 1 and
/// delta holds the whole change (README "Passes").
constexpr float k_relight_min_naug = 1e-4f;

/// The k_render_passes_layout image (README "Passes") with `photo_spec`'s
/// windows and metadata, the id channel pinned to float.
ImageBuf render_passes(const PassSources& sources, const ImageSpec& photo_spec);

/// A step coprime with n: s -> (s·step + shift) mod n permutes 0 … n−1.
inline uint64_t
coprime_step(uint64_t n, int which = 0)
{
    for (uint64_t candidate : { 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53 })
        if (std::gcd(candidate, n) == 1 && which-- == 0)
            return candidate;
    return 1;
}

/// Counter-based sampler of one camera sample or photon: dimension counter
/// advances deterministically along the path.
struct Sampler {
    uint64_t seed, stream, index;
    uint32_t dimension = 0;
    /// Stratum of this sample's first sky-under-water direction in a
    /// strata_x × strata_y grid over [0,1)² (−1: none), so that the spp
    /// samples of a pixel cover the hemisphere evenly.
    int stratum = -1, strata_x = 1, strata_y = 1;
    /// Set when a camera path of this sample escaped with the sun disc inside
    /// the 2×2 block of strata its stratum starts (adaptive sampling: a glint
    /// may lie in the strata a first pass did not take).
    bool near_sun = false;
    /// While the sky-under-water map is gathered: lighting paths that come
    /// back to the leaf under water end there and are listed (pixel,
    /// throughput) instead of being followed (the map solves them).
    std::vector<std::pair<uint32_t, float>>* water_returns = nullptr;
    float next() { return random01(seed, stream, index, dimension++); }
    /// Two numbers for a direction: in the sample's stratum the first time,
    /// independent after that.
    void next2(float& u1, float& u2)
    {
        u1 = next(), u2 = next();
        if (stratum >= 0) {
            u1 = (float(stratum % strata_x) + u1) / float(strata_x);
            u2 = (float(stratum / strata_x) + u2) / float(strata_y);
            stratum = -1;
        }
    }
};

/// A ray's first-order footprint (ray differentials, pbrt-v3 §10.1): how its
/// origin and direction change from one camera sample's stratum to the next
/// across the pixel, carried through every reflection and refraction so an
/// escaping ray knows the cone of directions it stands for.
struct Footprint {
    bool valid = false;
    V3f dodx { 0 }, dody { 0 }, dddx { 0 }, dddy { 0 };
    /// Where the centre of the sample's stratum lies, in units of the
    /// differentials: the stratum's directions are dir + (centre_x + α)·dddx
    /// + (centre_y + β)·dddy, α, β ∈ [−½, ½] (to first order), so the strata
    /// of a pixel tile its footprint without gaps or overlaps.
    float centre_x = 0, centre_y = 0;
    /// Lighting paths (no differentials): the cone of directions one sample
    /// of its integral stands for at its start (radians).
    float lighting_radius = 0;
    /// Angular radius of the cone of directions one sample stands for
    /// (radians): half the larger side of the parallelogram the two direction
    /// differentials span, at most 0.25.
    float cone_radius() const
    {
        if (!valid)
            return 0.0f;
        const float r = 0.5f * std::sqrt(std::max(dddx.length2(), dddy.length2()));
        return std::isfinite(r) ? std::min(r, 0.25f) : 0.25f;
    }
};

struct PathRay {
    V3f org, dir;
    Footprint fp;
};

/// What a path carries, which decides what its end sees.
enum class PathKind {
    /// Radiance towards the camera: an escaping ray sees the panorama and the
    /// sun disc; a leaf point under water its full light (caustic + sky).
    Camera,
    /// Light arriving at the proxy (sky-light cones, sky under water): an
    /// escaping ray sees the sky behind E_sky and no sun; a leaf point under
    /// water its sky light only — the sun through water, and what the surface
    /// traps of it, is the caustic's part (E_c), so nothing is counted twice.
    Lighting,
};

/// ΔE_env on a grid of nodes every `step` pixels (sky_light.cpp).
struct SkyGrid {
    int step = 1, nx = 0, ny = 0;
    bool used = false; ///< false: every pixel is computed at the pixel
    std::vector<V3f> delta; ///< per node
    std::vector<uint8_t> ok; ///< the node is on the proxy and not near a droplet
};
constexpr float k_sky_near
    = 1.25f; ///< bounding radii around a droplet where ΔE_env is computed at the pixel

struct CameraFrame;
class PixelTracer;
class PhotonTracer;

class Renderer {
public:
    Renderer(const DropletRenderSettings& s)
        : m_settings(s)
    {
    }

    bool setup(const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& solve,
        const ImageBuf& env, const MeshList& drops, std::vector<std::string>& warnings,
        std::string* error);
    bool has_droplets() const { return !m_droplets.empty(); }
    void scene_stats(DropletRenderStats& stats) const
    {
        stats.droplets = m_droplets.size();
        stats.proxy_triangles = m_stats_proxy_triangles;
        for (const auto& d : m_droplets)
            stats.droplet_triangles += d.indices.size() / 3;
        stats.bad_env_texels = m_env.bad_texels();
        stats.lens_aperture = m_lens.aperture;
        stats.lens_focus = m_lens.focus;
    }
    void photon_pass(DropletRenderStats& stats, const ProgressFn& progress);
    /// The pixels of `roi` (image coordinates; undefined: all) and the outputs.
    void camera_pass(
        DropletRenderResult& out, const ImageBuf& photo, OIIO::ROI roi, const ProgressFn& progress);

private:
    // Scene construction
    bool build_proxy(std::string* error);
    bool read_sky_visibility(const ImageBuf& solve, std::string* error);
    bool setup_sun(const ImageSpec& solve, const Imath::M33d& dfx_from_scene,
        std::vector<std::string>& warnings, std::string* error);
    bool setup_environment(const ImageBuf& env, double scene_yaw_degrees,
        std::vector<std::string>& warnings, std::string* error);
    bool read_pixel_data(const ImageBuf& proxy, const ImageBuf& solve,
        const std::vector<int>& proxy_channels, const std::vector<int>& solve_channels,
        std::vector<std::string>& warnings, std::string* error);
    bool setup_lens(const ImageSpec& photo, const ImageSpec& proxy,
        std::vector<std::string>& warnings, std::string* error);
    bool add_droplets(
        const MeshList& drops, std::vector<std::string>& warnings, std::string* error);
    void check_overlaps(std::vector<std::string>& warnings);
    void commit_scenes();
    /// m_pix_wet: the pixels whose proxy point lies under water (a ray up its
    /// normal leaves a droplet through its surface).
    void mark_wet_pixels();

    // Queries
    Hit intersect(RTCScene scene, const V3f& org, const V3f& dir, float tfar = k_inf) const;
    bool occluded(RTCScene scene, const V3f& org, const V3f& dir, float tfar = k_inf) const;
    void surface(const Hit& h, V3f& p, V3f& ng, V3f& ns) const;

    // Shading
    V3f escape_radiance(const PathRay& ray, PathKind kind, Sampler& rng) const;
    /// The mean of the sun disc's indicator over the directions a camera
    /// sample's stratum stands for (a point test without a footprint).
    float sun_fraction(const PathRay& ray, Sampler& rng) const;
    /// Unoccluded sky irradiance on normal n: the solve's model C_p·L_env
    /// (sky=solve) or the panorama's SH irradiance (sky=sh).
    V3f sky_irradiance(const V3f& n) const
    {
        if (!m_use_solve_sky) {
            // The panorama: SH9 of its sky plus its bright texels as
            // directional lights when SHRescale split them (dfx:sh9_residual,
            // dfx:bright_light_*), else the pure 9 coefficients.
            // The SH are the map's own; a turned map is evaluated at its normal.
            const Imath::V3d e_sh
                = sh9_irradiance(m_sh9, apply(m_env.pano_from_world(), Imath::V3d(n.x, n.y, n.z)));
            V3f e(std::max(0.0f, float(e_sh.x)), std::max(0.0f, float(e_sh.y)),
                std::max(0.0f, float(e_sh.z)));
            for (size_t j = 0; j < m_bright_dirs.size(); ++j)
                e += m_bright_power[j] * std::max(0.0f, n.dot(m_bright_dirs[j]));
            return e;
        }
        const float c_p = m_skydome ? 0.5f * k_pi_f * (1.0f + n.y) : k_pi_f;
        return c_p * m_lenv;
    }
    /// The sky radiance behind E_sky: what a droplet takes away from the sky
    /// light. sky=solve: the solve's uniform L_env (above the horizon only for
    /// the skydome model), so that ΔE_env is a change of the very E_sky that
    /// I_naug uses; sky=sh: the panorama.
    /// `radius`: the cone (radians) one lighting sample stands for; the
    /// panorama is averaged over it so that a small bright feature is not a
    /// lottery of which sample saw it (the integrals they estimate keep their
    /// value; the estimate's noise falls as the sample count grows).
    /// The unoccluded-by-droplets sky at proxy pixel i: the sky of its normal
    /// times the solve's visibility V_i, plus the interreflected R_i.
    V3f pixel_sky_irradiance(size_t i, const V3f& n) const
    {
        if (m_pix_sky_v.empty())
            return sky_irradiance(n);
        return sky_irradiance(n) * m_pix_sky_v[i] + m_pix_bounce[i];
    }
    /// The same at a proxy point reached along a path (the pixel it projects to).
    V3f sky_irradiance_at(const V3f& p, const V3f& n) const
    {
        double sx = 0, sy = 0;
        if (m_pix_sky_v.empty() || !m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy)
            || !(sx >= 0) || !(sy >= 0) || sx >= m_width || sy >= m_height)
            return sky_irradiance(n);
        return pixel_sky_irradiance(size_t(int(sy)) * m_width + size_t(int(sx)), n);
    }
    V3f sky_radiance(const V3f& dir, float radius = 0.0f) const
    {
        if (!m_use_solve_sky)
            return m_env.lookup(dir, m_settings.env_filter ? radius : 0.0f);
        return m_skydome && dir.y <= 0.0f ? V3f(0) : m_lenv;
    }
    /// `known`: the ray's first hit when the caller has already found it.
    /// `weight`: the path's throughput so far (for Russian roulette).
    V3f trace(PathRay ray, float ior, int depth, float weight, int inside, PathKind kind,
        Sampler& rng, const Hit* known = nullptr) const;
    V3f trace_dispersive(
        const PathRay& ray, PathKind kind, Sampler& rng, const Hit* known = nullptr) const;
    /// A point of the proxy with its shading data.
    struct ProxyPoint {
        V3f p, n, albedo;
        float k = 0;
    };
    /// From a hit on the proxy mesh (barycentric).
    ProxyPoint proxy_point_at_hit(const Hit& h) const;
    /// The leaf under a droplet's base point p (its pixel's data, bilinear
    /// over covered pixels; the base lies on the proxy): false off the image.
    bool proxy_point_under(const V3f& p, ProxyPoint& out) const;
    V3f proxy_radiance(ProxyPoint pt, const V3f& dir, bool under_water, PathKind kind, int depth,
        float weight, Sampler& rng) const;
    V3f proxy_radiance_at_hit(const Hit& h, const V3f& dir, bool under_water, PathKind kind,
        int depth, float weight, Sampler& rng) const
    {
        return proxy_radiance(proxy_point_at_hit(h), dir, under_water, kind, depth, weight, rng);
    }
    /// Sky irradiance on a leaf point under water (normal n into the water):
    /// one cosine-distributed lighting path through the water surface.
    V3f sky_under_water(
        const V3f& p, const V3f& n, int depth, float weight, float ior, Sampler& rng) const;
    /// The footprint of `ray` after it meets droplet hit `h` at p: position
    /// and shading-normal differentials on the tangent plane.
    void surface_differentials(const Hit& h, const PathRay& ray, const V3f& p, const V3f& ng,
        const V3f& ns, V3f dp[2], V3f dn[2]) const;
    /// Under water the direct sun is blocked by the droplet itself (its light
    /// through the water is the caustic E_c): 0 without a ray, the samples
    /// still drawn so that the random stream does not depend on it.
    float sun_visibility(const V3f& p, const V3f& n, Sampler& rng, bool under_water = false) const;
    V3f env_delta(const V3f& p, const V3f& n, int px, int py, Sampler& rng) const;
    /// E_c at a proxy point, from the pixels of its own region (wet or dry).
    V3f caustic_at(const V3f& p, bool wet) const;
    /// The sky-under-water map at a proxy point under water (bilinear over
    /// the wet pixels); false where the map has no value.
    bool sky_wet_at(const V3f& p, V3f& e_sky) const;

public:
    /// The light under water: the sky irradiance map of the leaf under the
    /// droplets and the sun's light the water surface traps (added to E_c),
    /// from water_rays lighting paths per node (× spp/16).
    void water_pass(DropletRenderStats& stats);

private:
    // water.cpp: water_pass's steps
    std::vector<uint32_t> wet_water_nodes(
        std::vector<size_t>& pixel_of, std::vector<size_t>& first_wet) const;
    void water_direct(const std::vector<uint32_t>& wet, const std::vector<size_t>& pixel_of,
        int rays, std::vector<V3f>& direct,
        std::vector<std::vector<std::pair<uint32_t, float>>>& returns) const;
    std::vector<V3f> solve_water(const std::vector<V3f>& d, const std::vector<uint32_t>& wet,
        const std::vector<size_t>& first_wet,
        const std::vector<std::vector<std::pair<uint32_t, float>>>& returns, int rays) const;
    std::vector<V3f> water_sun(const std::vector<uint32_t>& wet) const;
    void add_trapped_sun(const std::vector<V3f>& trapped, DropletRenderStats& stats);
    float specular_pow(float k, const V3f& n, const V3f& to_viewer) const;
    void footprint(std::vector<uint8_t>& mask);
    // photons.cpp
    friend class PhotonTracer;
    V3f camera_axis() const; ///< the camera's −Z in world
    void caustic_estimate(std::vector<float> (&power_grid)[2], DropletRenderStats& stats);
    // camera_pass.cpp
    friend class PixelTracer;
    void naug_pass(CameraFrame& f, DropletRenderStats& stats) const;
    void prepare_lens(CameraFrame& f, DropletRenderStats& stats) const;

    bool may_be_shadowed(const V3f& p, int x, int y) const;
    void write_images(DropletRenderResult& out, const CameraFrame& f, const ImageSpec& ps) const;
    /// dfx:droplet_ids: per droplet its id, input mesh index and name, the
    /// centre (world metres) and radius of its bounding sphere, and the
    /// pixel the centre projects to (passes.cpp).
    std::string droplet_ids_json() const;
    // sky_light.cpp: ΔE_env at a pixel, on the grid, and where the grid holds
    bool near_droplet(const V3f& p, int px, int py) const;
    V3f pixel_sky_delta(size_t i, int x, int y) const;
    void sky_grid_pass(
        SkyGrid& grid, const std::vector<uint8_t>& mask, DropletRenderStats& stats) const;
    V3f sky_delta(
        const SkyGrid& grid, const std::vector<uint8_t>& mask, size_t i, int x, int y) const;

    const DropletRenderSettings& m_settings;
    /// Samples per pixel as taken (sx·sy ≥ spp) over 16: photons and sky-light
    /// cone rays grow with it, so every estimate's noise falls with spp.
    double m_sample_scale = 1.0;
    int m_cone_rays = 4; ///< ΔE_env cone rays per pixel and droplet: env_rays × m_sample_scale
    Camera m_camera;
    Backplate m_backplate; // empty unless settings.backplate
    ThinLens m_lens; ///< pinhole unless enabled()
    int m_width = 0, m_height = 0;
    V3f m_esun, m_sundir;
    float m_sun_half_angle = 0, m_sun_cos_half = 1, m_alpha = 1;
    bool m_use_solve_sky = false, m_skydome = false;
    V3f m_lenv { 0, 0, 0 };
    V3f m_sun_radiance;
    EnvironmentMap m_env;
    Sh9 m_sh9 = sh9_zero(); // sky=sh: the SH part (the residual of the split when given)
    std::vector<V3f> m_bright_dirs, m_bright_power; // sky=sh: the split's directional lights

    // Per-pixel proxy data (row-major, W×H)
    std::vector<V3f> m_pix_n, m_pix_p, m_pix_albedo;
    std::vector<float> m_pix_a, m_pix_k;
    std::vector<float> m_pix_sky_v; // the solve's sky.V (empty: 1 everywhere)
    std::vector<V3f> m_pix_bounce; // the solve's bounce.R/G/B (empty: 0)
    std::vector<V3f> m_pix_caustic; // caustic irradiance E_c (W/m² in the solve's units)
    std::vector<uint8_t> m_pix_wet; // the proxy point is under water (inside a droplet's base)
    /// The sky-under-water map: nodes every k_water_step pixels (empty: none).
    static constexpr int k_water_step = 2;
    int m_water_nx = 0, m_water_ny = 0;
    std::vector<V3f> m_sky_wet;
    std::vector<uint8_t> m_sky_wet_ok;
    mutable std::atomic<size_t> m_water_fallbacks { 0 }; // leaf points under water off the map

public:
    size_t water_fallbacks() const { return m_water_fallbacks; }

private:
    // Proxy mesh
    std::vector<float> m_proxy_positions, m_proxy_normals, m_proxy_albedo, m_proxy_k;
    std::vector<uint32_t> m_proxy_indices;
    std::vector<DropletGeometry> m_droplets;

    // Droplets near each 32×32 tile (their screen box grown by the margin) and
    // their bounding spheres, for the ΔE_env cones.
    static constexpr int k_tile = 32;
    int m_tiles_x = 0, m_tiles_y = 0;
    std::vector<std::vector<int>> m_tile_droplets;
    std::vector<std::vector<int>>
        m_tile_casters; // droplets whose screen or shadow box meets the tile
    std::vector<std::array<int, 4>>
        m_env_box; // per droplet: sky-light box x0, y0, x1, y1 (inclusive)
    static constexpr uint8_t k_fp_camera = 1, k_fp_shadow = 2, k_fp_env = 4, k_fp_caustic = 8;
    std::vector<V3f> m_sphere_centre;
    std::vector<float> m_sphere_radius;
    size_t m_stats_proxy_triangles = 0;
    float m_plane_tolerance = 0; // |q − P| / |P| allowed on a pixel's tangent plane (4 pixels)
    mutable tbb::enumerable_thread_specific<size_t> m_ray_count { 0 };
    /// This thread's ray counter, found in m_ray_count once per thread and
    /// renderer (a hash lookup per ray costs a few % of the ray rate).
    size_t& ray_counter() const
    {
        thread_local uint64_t owner = 0;
        thread_local size_t* slot = nullptr;
        if (owner != m_id) {
            slot = &m_ray_count.local();
            owner = m_id;
        }
        return *slot;
    }
    const uint64_t m_id = next_renderer_id();
    static uint64_t next_renderer_id()
    {
        static std::atomic<uint64_t> counter { 0 };
        return ++counter;
    }

public:
    size_t rays_cast() const
    {
        size_t total = 0;
        for (size_t v : m_ray_count)
            total += v;
        return total;
    }

private:
    rt::Device m_device; // its errors are the render's (embree_errors)
    std::unique_ptr<rt::Scene> m_proxy_scene, m_drops_scene, m_all_scene;
    // Their handles: the proxy, the droplets, and both as instances.
    RTCScene m_scene_all = nullptr, m_scene_drops = nullptr, m_scene_proxy = nullptr;

public:
    /// What Embree reported (empty: nothing), taken once.
    std::string embree_errors() { return m_device.take_errors(); }
};

} // namespace dfx::render
