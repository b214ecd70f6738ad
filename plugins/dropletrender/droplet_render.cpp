// SPDX-License-Identifier: Apache-2.0
#include "droplet_render.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/task_arena.h>

#include <dfx/camera.h>
#include <dfx/metadata.h>

#include "environment.h"
#include "water_optics.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace dfx {

namespace render {

namespace {

constexpr unsigned k_proxy_geom = 0;  // geometry id of the proxy; droplet j is 1 + j
constexpr float k_inf = std::numeric_limits<float>::infinity();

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

/// The proxy shading of DESIGN.md §2, one expression for I_naug and I_aug so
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
    std::vector<float> positions;  // xyz, padded by one vertex for Embree's 16-byte loads
    std::vector<float> normals;
    std::vector<uint32_t> indices;
    std::vector<uint8_t> is_base;  // per triangle: all three vertices on the contact surface
    V3f box_min, box_max;
    double screen_x0 = 1e30, screen_y0 = 1e30, screen_x1 = -1e30, screen_y1 = -1e30;  // pixels
    double base_x0 = 1e30, base_y0 = 1e30, base_x1 = -1e30, base_y1 = -1e30;  // its base's box
    bool behind = false;           // some vertex is behind the camera (no screen box)
    size_t vertex_count = 0;
    int source_index = 0;          // index in the input MeshList
};

/// A step coprime with n: s -> (s·step + shift) mod n permutes 0 … n−1.
inline uint64_t
coprime_step(uint64_t n)
{
    for (uint64_t candidate : { 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53 })
        if (std::gcd(candidate, n) == 1)
            return candidate;
    return 1;
}

struct Hit {
    bool valid = false;
    unsigned geom = 0, prim = 0;
    float t = 0, u = 0, v = 0;
};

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

class Renderer {
public:
    Renderer(const DropletRenderSettings& s) : m_settings(s) {}
    ~Renderer();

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
    }
    void photon_pass(DropletRenderStats& stats, const ProgressFn& progress);
    void camera_pass(DropletRenderResult& out, const ImageBuf& photo, const ProgressFn& progress);

private:
    // Scene construction
    bool build_proxy(std::string* error);
    bool add_droplets(const MeshList& drops, std::vector<std::string>& warnings,
                      std::string* error);
    void check_overlaps(std::vector<std::string>& warnings);
    void commit_scenes();
    /// m_pix_wet: the pixels whose proxy point lies under water (a ray up its
    /// normal leaves a droplet through its surface).
    void mark_wet_pixels();

    // Queries
    Hit intersect(RTCScene scene, const V3f& org, const V3f& dir,
                  float tfar = k_inf) const;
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
            V3f e = sh9_irradiance_rgb(m_sh9, n);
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
    V3f trace_dispersive(const PathRay& ray, PathKind kind, Sampler& rng,
                         const Hit* known = nullptr) const;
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
    V3f sky_under_water(const V3f& p, const V3f& n, int depth, float weight, float ior,
                        Sampler& rng) const;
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
    float specular_pow(float k, const V3f& n, const V3f& to_viewer) const;
    void footprint(std::vector<uint8_t>& mask);

    const DropletRenderSettings& m_settings;
    /// Samples per pixel as taken (sx·sy ≥ spp) over 16: photons and sky-light
    /// cone rays grow with it, so every estimate's noise falls with spp.
    double m_sample_scale = 1.0;
    int m_cone_rays = 4;  ///< ΔE_env cone rays per pixel and droplet: env_rays × m_sample_scale
    Camera m_camera;
    int m_width = 0, m_height = 0;
    V3f m_esun, m_sundir;
    float m_sun_half_angle = 0, m_sun_cos_half = 1, m_alpha = 1;
    bool m_use_solve_sky = false, m_skydome = false;
    V3f m_lenv { 0, 0, 0 };
    V3f m_sun_radiance;
    EnvironmentMap m_env;
    std::vector<float> m_sh9;  // sky=sh: the SH part (the residual of the split when given)
    std::vector<V3f> m_bright_dirs, m_bright_power;  // sky=sh: the split's directional lights

    // Per-pixel proxy data (row-major, W×H)
    std::vector<V3f> m_pix_n, m_pix_p, m_pix_albedo;
    std::vector<float> m_pix_a, m_pix_k;
    std::vector<V3f> m_pix_caustic;  // caustic irradiance E_c (W/m² in the solve's units)
    std::vector<uint8_t> m_pix_wet;  // the proxy point is under water (inside a droplet's base)
    /// The sky-under-water map: nodes every k_water_step pixels (empty: none).
    static constexpr int k_water_step = 2;
    int m_water_nx = 0, m_water_ny = 0;
    std::vector<V3f> m_sky_wet;
    std::vector<uint8_t> m_sky_wet_ok;
    mutable std::atomic<size_t> m_water_fallbacks { 0 };  // leaf points under water off the map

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
    std::vector<std::vector<int>> m_tile_casters;  // droplets whose screen or shadow box meets the tile
    std::vector<std::array<int, 4>> m_env_box;  // per droplet: sky-light box x0, y0, x1, y1 (inclusive)
    static constexpr uint8_t k_fp_camera = 1, k_fp_shadow = 2, k_fp_env = 4, k_fp_caustic = 8;
    std::vector<V3f> m_sphere_centre;
    std::vector<float> m_sphere_radius;
    size_t m_stats_proxy_triangles = 0;
    float m_plane_tolerance = 0;  // |q − P| / |P| allowed on a pixel's tangent plane (4 pixels)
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
    RTCDevice m_device = nullptr;
    RTCScene m_scene_all = nullptr, m_scene_drops = nullptr, m_scene_proxy = nullptr;
};

Renderer::~Renderer()
{
    if (m_scene_all)
        rtcReleaseScene(m_scene_all);
    if (m_scene_drops)
        rtcReleaseScene(m_scene_drops);
    if (m_scene_proxy)
        rtcReleaseScene(m_scene_proxy);
    if (m_device)
        rtcReleaseDevice(m_device);
}

// --- Setup -------------------------------------------------------------------

int
find_channel(const ImageSpec& spec, const char* name)
{
    return spec.channelindex(name);
}

bool
read_channels(const ImageBuf& buf, const std::vector<int>& channels, std::vector<float>& out)
{
    const ImageSpec& spec = buf.spec();
    const size_t n = size_t(spec.width) * spec.height;
    std::vector<float> all(n * spec.nchannels);
    if (!buf.get_pixels(buf.roi(), OIIO::TypeFloat, all.data()))
        return false;
    out.resize(n * channels.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i)
            for (size_t c = 0; c < channels.size(); ++c)
                out[i * channels.size() + c]
                    = channels[c] >= 0 ? all[i * spec.nchannels + channels[c]] : 0.0f;
    });
    return true;
}

bool
Renderer::setup(const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& solve,
                const ImageBuf& env, const MeshList& drops, std::vector<std::string>& warnings,
                std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    const ImageSpec &ps = photo.spec(), &xs = proxy.spec(), &ss = solve.spec();
    m_width = ps.width;
    m_height = ps.height;
    if (ps.nchannels < 3)
        return fail("photo has " + std::to_string(ps.nchannels) + " channel(s); RGB is needed");
    if (xs.width != m_width || xs.height != m_height)
        return fail("proxy is " + std::to_string(xs.width) + "x" + std::to_string(xs.height)
                    + " but the photo is " + std::to_string(m_width) + "x"
                    + std::to_string(m_height));
    if (ss.width != m_width || ss.height != m_height)
        return fail("solve is " + std::to_string(ss.width) + "x" + std::to_string(ss.height)
                    + " but the photo is " + std::to_string(m_width) + "x"
                    + std::to_string(m_height));
    static const char* proxy_names[] = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    std::vector<int> proxy_channels;
    for (const char* name : proxy_names) {
        const int c = find_channel(xs, name);
        if (c < 0)
            return fail(std::string("proxy has no channel '") + name
                        + "' (PROXY layout: N.X,N.Y,N.Z,P.X,P.Y,P.Z,A)");
        proxy_channels.push_back(c);
    }
    std::vector<int> solve_channels = { find_channel(ss, "albedo.R"), find_channel(ss, "albedo.G"),
                                        find_channel(ss, "albedo.B"),
                                        find_channel(ss, "specular.k") };
    for (int c = 0; c < 3; ++c)
        if (solve_channels[c] < 0)
            return fail("solve has no channels albedo.R,albedo.G,albedo.B (SOLVE layout)");

    // Sun: explicit parameters override the solve's metadata (DESIGN.md §2).
    std::vector<float> esun = m_settings.esun, sundir = m_settings.sundir;
    if (esun.empty() && !get_float_array(ss, "dfx:Esun", esun, 3))
        return fail("solve has no dfx:Esun metadata and no esun= was given");
    if (sundir.empty() && !get_float_array(ss, "dfx:sundir", sundir, 3))
        return fail("solve has no dfx:sundir metadata and no sundir= was given");
    if (esun.size() != 3 || sundir.size() != 3)
        return fail("E_sun and the sun direction need 3 values each");
    m_esun = V3f(esun[0], esun[1], esun[2]);
    m_sundir = V3f(sundir[0], sundir[1], sundir[2]);
    if (!finite3(m_esun) || std::min({ m_esun.x, m_esun.y, m_esun.z }) < 0.0f)
        return fail("E_sun must be finite and non-negative");
    if (!finite3(m_sundir) || m_sundir.length() < 1e-6f)
        return fail("the sun direction is zero or not finite");
    m_sundir.normalize();
    m_alpha = solve.spec().get_float_attribute("dfx:alpha", 1.0f);
    std::vector<float> lenv;
    if (m_settings.sky == "solve") {
        if (get_float_array(ss, "dfx:Lenv", lenv, 3)) {
            m_use_solve_sky = true;
            m_lenv = V3f(lenv[0], lenv[1], lenv[2]);
            m_skydome = ss.get_string_attribute("dfx:Cmodel") == "skydome";
            if (!finite3(m_lenv))
                return fail("solve: dfx:Lenv is not finite");
        } else {
            warnings.push_back("solve has no dfx:Lenv: the sky irradiance comes from the "
                               "panorama's SH (sky=sh)");
        }
    }
    {
        const int spp = std::max(1, m_settings.spp);
        const int sx = std::max(1, int(std::lround(std::sqrt(double(spp)))));
        m_sample_scale = double(sx * ((spp + sx - 1) / sx)) / 16.0;
        m_cone_rays = std::max(1, int(std::lround(std::max(1, m_settings.env_rays) * m_sample_scale)));
    }
    m_sun_half_angle = 0.5f * m_settings.sun_diameter_degrees * k_pi_f / 180.0f;
    m_sun_cos_half = std::cos(m_sun_half_angle);
    const float sun_solid_angle = 2.0f * k_pi_f * (1.0f - m_sun_cos_half);
    m_sun_radiance = sun_solid_angle > 0 ? m_esun / sun_solid_angle : V3f(0);

    // Camera from the proxy (else the solve), as ProxyGeometry stored it.
    double hfov = 0, pitch = 0, roll = 0;
    if (!get_camera_metadata(xs, hfov, pitch, roll) && !get_camera_metadata(ss, hfov, pitch, roll))
        return fail("proxy has no camera metadata (dfx:hfov, dfx:pitch, dfx:roll)");
    m_camera = make_camera(m_width, m_height, hfov, nullptr, pitch, roll);
    m_plane_tolerance = float(4.0 / std::max(1e-9, m_camera.focal_pixels));

    // Environment: sanitised panorama, SH from dfx:sh9 or projected here.
    std::string why;
    if (!m_env.load(env, &why))
        return fail("env: " + why);
    if (m_env.bad_texels())
        warnings.push_back("env: " + std::to_string(m_env.bad_texels())
                           + " texel(s) were NaN, infinite or negative and were set to 0");
    std::vector<float> dirs, power;
    const int lights = env.spec().get_int_attribute("dfx:bright_lights", 0);
    if (!m_env.bad_texels() && get_float_array(env.spec(), "dfx:sh9_residual", m_sh9, 27)
        && (lights == 0
            || (get_float_array(env.spec(), "dfx:bright_light_dirs", dirs, 3 * lights)
                && get_float_array(env.spec(), "dfx:bright_light_power", power, 3 * lights)))) {
        for (int j = 0; j < lights; ++j) {
            const V3f d(dirs[3 * j], dirs[3 * j + 1], dirs[3 * j + 2]);
            const V3f w(power[3 * j], power[3 * j + 1], power[3 * j + 2]);
            if (finite3(d) && finite3(w) && d.length() > 0.5f) {
                m_bright_dirs.push_back(d.normalized());
                m_bright_power.push_back(w);
            }
        }
    } else if (!get_float_array(env.spec(), "dfx:sh9", m_sh9, 27) || m_env.bad_texels()) {
        m_sh9 = m_env.project_sh9();
    }
    for (float& v : m_sh9)
        if (!std::isfinite(v))
            v = 0.0f;

    // Per-pixel proxy and albedo data.
    std::vector<float> px, sv;
    if (!read_channels(proxy, proxy_channels, px))
        return fail("proxy: cannot read pixels");
    if (!read_channels(solve, solve_channels, sv))
        return fail("solve: cannot read pixels");
    const size_t n = size_t(m_width) * m_height;
    m_pix_n.resize(n);
    m_pix_p.resize(n);
    m_pix_albedo.resize(n);
    m_pix_a.resize(n);
    m_pix_k.resize(n);
    std::atomic<size_t> bad_count { 0 };
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& range) {
    size_t bad = 0;
    for (size_t i = range.begin(); i != range.end(); ++i) {
        const float* q = &px[7 * i];
        V3f nn(q[0], q[1], q[2]), pp(q[3], q[4], q[5]);
        float a = q[6];
        if (!finite3(nn) || !finite3(pp) || !std::isfinite(a) || nn.length() < 1e-6f)
            a = 0.0f;
        a = std::clamp(a, 0.0f, 1.0f);
        if (a > 0.0f) {
            nn.normalize();
        } else {
            nn = V3f(0);
            pp = V3f(0);
        }
        m_pix_n[i] = nn;
        m_pix_p[i] = pp;
        m_pix_a[i] = a;
        V3f alb(sv[4 * i], sv[4 * i + 1], sv[4 * i + 2]);
        float k = sv[4 * i + 3];
        if (!finite3(alb) || !std::isfinite(k)) {
            alb = V3f(0);
            k = 0;
            ++bad;
        }
        for (int c = 0; c < 3; ++c)
            alb[c] = std::clamp(alb[c], 0.0f, 1.0f);
        m_pix_albedo[i] = alb;
        m_pix_k[i] = m_settings.specular ? std::max(0.0f, k) : 0.0f;
    }
    bad_count += bad;
    });
    const size_t bad = bad_count;
    if (bad)
        warnings.push_back("solve: " + std::to_string(bad)
                           + " pixel(s) with non-finite albedo/specular were set to 0");
    m_pix_caustic.assign(n, V3f(0));

    m_device = rtcNewDevice(nullptr);
    if (!m_device)
        return fail("Embree: cannot create a device");
    if (!add_droplets(drops, warnings, error))
        return false;
    if (!build_proxy(error))
        return false;
    for (const DropletGeometry& d : m_droplets) {
        const V3f c = 0.5f * (d.box_min + d.box_max);
        float r = 0;
        for (size_t i = 0; i < d.vertex_count; ++i)
            r = std::max(r, (load3(&d.positions[3 * i]) - c).length());
        m_sphere_centre.push_back(c);
        m_sphere_radius.push_back(r * 1.001f + 1e-7f);
    }
    commit_scenes();
    mark_wet_pixels();
    m_stats_proxy_triangles = m_proxy_indices.size() / 3;
    if (m_droplets.size() > 1)
        check_overlaps(warnings);
    return true;
}

RTCGeometry
make_triangle_geometry(RTCDevice device, const std::vector<float>& positions, size_t vertex_count,
                       const std::vector<uint32_t>& indices,
                       RTCBuildQuality quality = RTC_BUILD_QUALITY_HIGH)
{
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, positions.data(), 0,
                               3 * sizeof(float), vertex_count);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, indices.data(), 0,
                               3 * sizeof(uint32_t), indices.size() / 3);
    rtcSetGeometryBuildQuality(g, quality);
    rtcCommitGeometry(g);
    return g;
}

bool
Renderer::build_proxy(std::string* error)
{
    // One vertex per covered pixel centre, two triangles per covered 2×2 quad,
    // only in the region light through the droplets can reach: each droplet's
    // screen box and the box of its shadow on the local tangent plane, both
    // grown by max(48 px, 1.5 × the box size). (A full 1080p proxy is 4 M
    // triangles; rays that leave this region see the panorama.)
    std::vector<uint8_t> region(size_t(m_width) * m_height, m_settings.trace_all ? 1 : 0);
    auto fill = [&](double x0, double y0, double x1, double y1) {
        const double grow = std::min(4.0 * (m_width + m_height),
                                     std::max(48.0, 1.5 * std::max(x1 - x0, y1 - y0)));
        x0 = std::clamp(x0 - grow, -2.0, m_width + 2.0), x1 = std::clamp(x1 + grow, -2.0, m_width + 2.0);
        y0 = std::clamp(y0 - grow, -2.0, m_height + 2.0), y1 = std::clamp(y1 + grow, -2.0, m_height + 2.0);
        const int ix0 = std::max(0, int(std::floor(x0))), iy0 = std::max(0, int(std::floor(y0))),
                  ix1 = std::min(m_width - 1, int(std::ceil(x1))),
                  iy1 = std::min(m_height - 1, int(std::ceil(y1)));
        if (ix0 > ix1 || iy0 > iy1)
            return;  // off screen
        for (int y = iy0; y <= iy1; ++y)
            std::fill(region.begin() + size_t(y) * m_width + ix0,
                      region.begin() + size_t(y) * m_width + ix1 + 1, 1);
    };
    for (const DropletGeometry& d : m_droplets) {
        const double x0 = d.screen_x0, y0 = d.screen_y0, x1 = d.screen_x1, y1 = d.screen_y1;
        double sx0 = 1e30, sy0 = 1e30, sx1 = -1e30, sy1 = -1e30;
        if (d.behind) {
            std::fill(region.begin(), region.end(), 1);
            break;
        }
        if (x1 < x0)
            continue;
        fill(x0, y0, x1, y1);
        // Shadow on the tangent plane of the proxy under the droplet's box centre.
        const int cx = std::clamp(int(0.5 * (x0 + x1)), 0, m_width - 1),
                  cy = std::clamp(int(0.5 * (y0 + y1)), 0, m_height - 1);
        const size_t ci = size_t(cy) * m_width + cx;
        const float l_dot_n = m_sundir.dot(m_pix_n[ci]);
        if (m_pix_a[ci] <= 0.0f || l_dot_n < 0.05f)
            continue;
        for (size_t i = 0; i < d.vertex_count; ++i) {
            const V3f p = load3(&d.positions[3 * i]);
            const float t = (p - m_pix_p[ci]).dot(m_pix_n[ci]) / l_dot_n;
            const V3f q = p - t * m_sundir;
            double sx, sy;
            if (m_camera.project(Imath::V3d(q.x, q.y, q.z), sx, sy))
                sx0 = std::min(sx0, sx), sy0 = std::min(sy0, sy), sx1 = std::max(sx1, sx),
                sy1 = std::max(sy1, sy);
        }
        if (sx1 >= sx0)
            fill(sx0, sy0, sx1, sy1);
    }
    std::vector<int> vertex_of(size_t(m_width) * m_height, -1);
    size_t count = 0;
    for (size_t i = 0; i < vertex_of.size(); ++i)
        if (m_pix_a[i] > 0.0f && region[i])
            vertex_of[i] = int(count++);
    m_proxy_positions.assign(3 * (count + 1), 0.0f);
    m_proxy_normals.assign(3 * (count + 1), 0.0f);
    m_proxy_albedo.assign(3 * (count + 1), 0.0f);
    m_proxy_k.assign(count + 1, 0.0f);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, vertex_of.size(), 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            const int v = vertex_of[i];
            if (v < 0)
                continue;
            for (int c = 0; c < 3; ++c) {
                m_proxy_positions[3 * v + c] = m_pix_p[i][c];
                m_proxy_normals[3 * v + c] = m_pix_n[i][c];
                m_proxy_albedo[3 * v + c] = m_pix_albedo[i][c];
            }
            m_proxy_k[v] = m_pix_k[i];
        }
    });
    // Two triangles per covered quad, rows in order (a count pass, then a fill).
    auto quad = [&](int x, int y, uint32_t* t) {
        const int a = vertex_of[size_t(y) * m_width + x], b = vertex_of[size_t(y) * m_width + x + 1],
                  c = vertex_of[size_t(y + 1) * m_width + x],
                  d = vertex_of[size_t(y + 1) * m_width + x + 1];
        if (a < 0 || b < 0 || c < 0 || d < 0)
            return false;
        if (t) {
            t[0] = uint32_t(a), t[1] = uint32_t(c), t[2] = uint32_t(b);
            t[3] = uint32_t(b), t[4] = uint32_t(c), t[5] = uint32_t(d);
        }
        return true;
    };
    const int rows = std::max(0, m_height - 1);
    std::vector<size_t> row_start(size_t(rows) + 1, 0);
    tbb::parallel_for(0, rows, [&](int y) {
        size_t quads = 0;
        for (int x = 0; x + 1 < m_width; ++x)
            quads += quad(x, y, nullptr);
        row_start[size_t(y) + 1] = quads;
    });
    for (int y = 0; y < rows; ++y)
        row_start[size_t(y) + 1] += row_start[size_t(y)];
    m_proxy_indices.resize(6 * row_start[size_t(rows)]);
    tbb::parallel_for(0, rows, [&](int y) {
        uint32_t* t = m_proxy_indices.data() + 6 * row_start[size_t(y)];
        for (int x = 0; x + 1 < m_width; ++x)
            if (quad(x, y, t))
                t += 6;
    });
    return true;
}

bool
Renderer::add_droplets(const MeshList& drops, std::vector<std::string>& warnings,
                       std::string* error)
{
    // Each droplet on its own (in parallel); warnings and geometry are kept in
    // input order.
    std::vector<std::vector<std::string>> notes(drops.size());
    std::vector<DropletGeometry> built(drops.size());
    std::vector<uint8_t> usable(drops.size(), 0);
    tbb::parallel_for(size_t(0), drops.size(), [&](size_t j) {
        std::vector<std::string>& warnings = notes[j];
        const TriangleMesh& mesh = drops[j];
        const std::string label = "droplet " + std::to_string(j)
                                  + (mesh.name.empty() ? "" : " '" + mesh.name + "'");
        if (mesh.positions.empty() || mesh.triangles.empty()) {
            warnings.push_back(label + " is empty; skipped");
            return;
        }
        bool ok = true;
        for (const auto& p : mesh.positions)
            ok = ok && std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
        for (const auto& t : mesh.triangles)
            for (int c = 0; c < 3; ++c)
                ok = ok && t[c] >= 0 && size_t(t[c]) < mesh.positions.size();
        if (!ok) {
            warnings.push_back(label
                               + " has non-finite positions or out-of-range indices; skipped");
            return;
        }
        std::string why;
        if (!is_watertight(mesh, &why))
            warnings.push_back(label + " is not closed (" + why
                               + "); refraction through it is approximate");
        TriangleMesh with_normals;
        const TriangleMesh* src = &mesh;
        bool normals_ok = mesh.normals.size() == mesh.positions.size();
        for (size_t i = 0; normals_ok && i < mesh.normals.size(); ++i)
            normals_ok = std::isfinite(mesh.normals[i].x) && mesh.normals[i].length() > 0.5f;
        if (!normals_ok) {
            with_normals = mesh;
            compute_vertex_normals(with_normals);
            src = &with_normals;
        }
        DropletGeometry g;
        g.source_index = int(j);
        g.vertex_count = src->positions.size();
        g.positions.assign(3 * (g.vertex_count + 1), 0.0f);
        g.normals.assign(3 * (g.vertex_count + 1), 0.0f);
        g.box_min = V3f(k_inf);
        g.box_max = V3f(-k_inf);
        for (size_t i = 0; i < g.vertex_count; ++i) {
            const V3f p = src->positions[i];
            const V3f nn = src->normals[i].normalized();
            for (int c = 0; c < 3; ++c) {
                g.positions[3 * i + c] = p[c];
                g.normals[3 * i + c] = nn[c];
                g.box_min[c] = std::min(g.box_min[c], p[c]);
                g.box_max[c] = std::max(g.box_max[c], p[c]);
            }
        }
        std::vector<uint8_t> contact(g.vertex_count, 0);
        for (int v : src->contact_vertices)
            if (v >= 0 && size_t(v) < g.vertex_count)
                contact[size_t(v)] = 1;
        const bool has_contact = !src->contact_vertices.empty();
        g.indices.reserve(3 * src->triangles.size());
        g.is_base.reserve(src->triangles.size());
        for (const auto& t : src->triangles) {
            g.indices.insert(g.indices.end(), { uint32_t(t.x), uint32_t(t.y), uint32_t(t.z) });
            g.is_base.push_back(contact[size_t(t.x)] && contact[size_t(t.y)] && contact[size_t(t.z)]);
        }
        // Where is it on screen (kept for the proxy region and the footprint),
        // and what lies under it?
        double &x0 = g.screen_x0, &y0 = g.screen_y0, &x1 = g.screen_x1, &y1 = g.screen_y1;
        bool& behind = g.behind;
        int on_proxy = 0, tested = 0;
        for (size_t i = 0; i < g.vertex_count; ++i) {
            double sx, sy;
            const V3f p = src->positions[i];
            if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy)) {
                behind = true;
                continue;
            }
            x0 = std::min(x0, sx), y0 = std::min(y0, sy), x1 = std::max(x1, sx),
            y1 = std::max(y1, sy);
            if (has_contact && !contact[i])
                continue;
            if (has_contact)
                g.base_x0 = std::min(g.base_x0, sx), g.base_y0 = std::min(g.base_y0, sy),
                g.base_x1 = std::max(g.base_x1, sx), g.base_y1 = std::max(g.base_y1, sy);
            ++tested;
            const int ix = int(std::floor(sx)), iy = int(std::floor(sy));
            if (ix >= 0 && iy >= 0 && ix < m_width && iy < m_height
                && m_pix_a[size_t(iy) * m_width + ix] > 0.0f)
                ++on_proxy;
        }
        if (behind)
            warnings.push_back(label + " reaches behind the camera");
        if (x1 < 0 || y1 < 0 || x0 > m_width || y0 > m_height)
            warnings.push_back(label
                               + " lies outside the image; only its shadow and caustic can show");
        else if (tested > 0 && on_proxy == 0)
            warnings.push_back(label
                               + " is off the proxy (no proxy surface under its contact line); "
                                 "it is rendered floating, with no shadow on the photo");
        built[j] = std::move(g);
        usable[j] = 1;
    });
    for (size_t j = 0; j < drops.size(); ++j) {
        warnings.insert(warnings.end(), notes[j].begin(), notes[j].end());
        if (usable[j])
            m_droplets.push_back(std::move(built[j]));
    }
    return true;
}

void
Renderer::commit_scenes()
{
    // Two scenes of geometry (the proxy, the droplets) and a top-level scene
    // that instances both with identity transforms, so that the proxy's BVH
    // (4 M triangles at 1080p) is built once. A hit in the top-level scene
    // reports the geometry id inside its instanced scene: k_proxy_geom or 1 + j.
    m_scene_all = rtcNewScene(m_device);
    m_scene_drops = rtcNewScene(m_device);
    m_scene_proxy = rtcNewScene(m_device);
    for (RTCScene s : { m_scene_all, m_scene_drops, m_scene_proxy }) {
        rtcSetSceneFlags(s, RTC_SCENE_FLAG_ROBUST);
        rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_MEDIUM);
    }
    if (!m_proxy_indices.empty()) {
        RTCGeometry g = make_triangle_geometry(m_device, m_proxy_positions,
                                               m_proxy_positions.size() / 3 - 1, m_proxy_indices,
                                               RTC_BUILD_QUALITY_MEDIUM);
        rtcAttachGeometryByID(m_scene_proxy, g, k_proxy_geom);
        rtcReleaseGeometry(g);
    }
    for (size_t j = 0; j < m_droplets.size(); ++j) {
        const DropletGeometry& d = m_droplets[j];
        RTCGeometry g = make_triangle_geometry(m_device, d.positions, d.vertex_count, d.indices);
        rtcAttachGeometryByID(m_scene_drops, g, unsigned(1 + j));
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(m_scene_drops);
    rtcCommitScene(m_scene_proxy);
    static const float identity[12] = { 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0 };
    for (RTCScene child : { m_scene_proxy, m_scene_drops }) {
        RTCGeometry inst = rtcNewGeometry(m_device, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(inst, child);
        rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity);
        rtcCommitGeometry(inst);
        rtcAttachGeometry(m_scene_all, inst);
        rtcReleaseGeometry(inst);
    }
    rtcCommitScene(m_scene_all);
}

void
Renderer::mark_wet_pixels()
{
    const size_t n = size_t(m_width) * m_height;
    m_pix_wet.assign(n, 0);
    std::vector<uint8_t> candidate(n, 0);
    for (const DropletGeometry& d : m_droplets) {
        if (d.behind) {
            std::fill(candidate.begin(), candidate.end(), 1);
            break;
        }
        if (d.base_x1 < d.base_x0)
            continue;  // no base (a hanging droplet, or one off the proxy)
        const int x0 = std::max(0, int(std::floor(d.base_x0)) - 1),
                  x1 = std::min(m_width - 1, int(std::ceil(d.base_x1)) + 1),
                  y0 = std::max(0, int(std::floor(d.base_y0)) - 1),
                  y1 = std::min(m_height - 1, int(std::ceil(d.base_y1)) + 1);
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x)
                candidate[size_t(y) * m_width + x] = 1;
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            if (!candidate[i] || m_pix_a[i] <= 0.0f)
                continue;
            const V3f nn = m_pix_n[i];
            V3f o = offset_ray_origin(m_pix_p[i], nn);
            for (int guard = 0; guard < 4; ++guard) {
                const Hit h = intersect(m_scene_drops, o, nn);
                if (!h.valid)
                    break;
                V3f p, ng, ns;
                surface(h, p, ng, ns);
                const bool entering = nn.dot(ng) < 0.0f;
                if (entering && m_droplets[h.geom - 1].is_base[h.prim]) {
                    o = offset_ray_origin(p, -ng);  // the base from below: look on
                    continue;
                }
                m_pix_wet[i] = !entering;
                break;
            }
        }
    });
}

void
Renderer::check_overlaps(std::vector<std::string>& warnings)
{
    // Candidate pairs by box overlap (sorted sweep on x), then a parity test of
    // a few vertices of one droplet against the other.
    std::vector<size_t> order(m_droplets.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](size_t a, size_t b) { return m_droplets[a].box_min.x < m_droplets[b].box_min.x; });
    size_t reported = 0, pairs = 0;
    for (size_t ia = 0; ia < order.size(); ++ia) {
        const DropletGeometry& A = m_droplets[order[ia]];
        for (size_t ib = ia + 1; ib < order.size(); ++ib) {
            const DropletGeometry& B = m_droplets[order[ib]];
            if (B.box_min.x > A.box_max.x)
                break;
            bool boxes = true;
            for (int c = 1; c < 3; ++c)
                boxes = boxes && A.box_min[c] <= B.box_max[c] && B.box_min[c] <= A.box_max[c];
            if (!boxes)
                continue;
            // Is some vertex of A strictly inside B (odd crossings along +Y')?
            const unsigned geom_b = unsigned(1 + order[ib]);
            bool inside = false;
            const size_t step = std::max<size_t>(1, A.vertex_count / 64);
            for (size_t i = 0; i < A.vertex_count && !inside; i += step) {
                V3f org(A.positions[3 * i], A.positions[3 * i + 1], A.positions[3 * i + 2]);
                if (org.x < B.box_min.x || org.x > B.box_max.x || org.y < B.box_min.y
                    || org.y > B.box_max.y || org.z < B.box_min.z || org.z > B.box_max.z)
                    continue;
                const V3f dir = V3f(0.267f, 0.873f, 0.408f).normalized();
                int crossings = 0;
                float tnear = 0;
                for (int guard = 0; guard < 64; ++guard) {
                    RTCIntersectContext context;
                    rtcInitIntersectContext(&context);
                    RTCRayHit rh {};
                    rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
                    rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
                    rh.ray.tnear = tnear, rh.ray.tfar = k_inf, rh.ray.mask = unsigned(-1);
                    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                    rtcIntersect1(m_scene_drops, &context, &rh);
                    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
                        break;
                    if (rh.hit.geomID == geom_b)
                        ++crossings;
                    tnear = rh.ray.tfar * 1.0001f + 1e-7f;
                }
                inside = (crossings % 2) == 1;
            }
            if (inside) {
                ++pairs;
                if (reported++ < 5)
                    warnings.push_back(
                        "droplets " + std::to_string(A.source_index) + " and "
                        + std::to_string(B.source_index)
                        + " overlap; they are rendered as one body of water (their union)");
            }
        }
    }
    if (pairs > 5)
        warnings.push_back(std::to_string(pairs) + " overlapping droplet pairs in all");
}

// --- Queries -------------------------------------------------------------------

Hit
Renderer::intersect(RTCScene scene, const V3f& org, const V3f& dir, float tfar) const
{
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh;
    rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
    rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = tfar;
    rh.ray.time = 0.0f;
    rh.ray.mask = unsigned(-1);
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    ++ray_counter();
    Hit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
        return h;
    h.valid = true;
    h.geom = rh.hit.geomID;
    h.prim = rh.hit.primID;
    h.t = rh.ray.tfar;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    return h;
}

bool
Renderer::occluded(RTCScene scene, const V3f& org, const V3f& dir, float tfar) const
{
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray;
    ray.org_x = org.x, ray.org_y = org.y, ray.org_z = org.z;
    ray.dir_x = dir.x, ray.dir_y = dir.y, ray.dir_z = dir.z;
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = unsigned(-1);
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(scene, &context, &ray);
    ++ray_counter();
    return ray.tfar < 0.0f;
}

void
Renderer::surface(const Hit& h, V3f& p, V3f& ng, V3f& ns) const
{
    const float* pos;
    const float* nrm;
    const uint32_t* tri;
    if (h.geom == k_proxy_geom) {
        pos = m_proxy_positions.data();
        nrm = m_proxy_normals.data();
        tri = &m_proxy_indices[3 * size_t(h.prim)];
    } else {
        const DropletGeometry& d = m_droplets[h.geom - 1];
        pos = d.positions.data();
        nrm = d.normals.data();
        tri = &d.indices[3 * size_t(h.prim)];
    }
    const V3f p0 = load3(pos + 3 * tri[0]), p1 = load3(pos + 3 * tri[1]), p2 = load3(pos + 3 * tri[2]);
    const V3f n0 = load3(nrm + 3 * tri[0]), n1 = load3(nrm + 3 * tri[1]), n2 = load3(nrm + 3 * tri[2]);
    const float w = 1.0f - h.u - h.v;
    // Barycentric position is more accurate than org + t·dir (tech-research §5).
    p = w * p0 + h.u * p1 + h.v * p2;
    ng = (p1 - p0).cross(p2 - p0);  // counter-clockwise seen from outside → outward
    const float len = ng.length();
    ng = len > 0 ? ng / len : V3f(0, 1, 0);
    ns = w * n0 + h.u * n1 + h.v * n2;
    const float ls = ns.length();
    ns = ls > 1e-12f ? ns / ls : ng;
}

// --- Shading -------------------------------------------------------------------

float
Renderer::sun_fraction(const PathRay& ray, Sampler& rng) const
{
    constexpr float rho_reach_scale = 2.0f;
    const V3f& l = m_sundir;
    if (!ray.fp.valid)
        return ray.dir.dot(l) >= m_sun_cos_half ? 1.0f : 0.0f;
    // In the plane perpendicular to the sun (small angles), the stratum is
    // the parallelogram c + α·a + β·b (α, β ∈ [−½, ½]) and the sun a disc of
    // radius ρ at the origin. The mean of the disc's indicator over the
    // parallelogram is |disc ∩ parallelogram| / |parallelogram|, estimated
    // deterministically with 8×8 points of the smaller shape. The strata of a
    // pixel tile its footprint, so a glint — the disc's image, often far
    // smaller than a pixel — gets its whole energy, spread over the pixels
    // its footprint covers, whatever the jitter: no lottery of which sample
    // hit the disc.
    const Footprint& fp = ray.fp;
    // Cheap rejection first: the stratum's centre lies within (|a| + |b|)/2
    // of the ray's direction and the far corner of its 2×2 block (the
    // adaptive test below) within 2(|a| + |b|).
    const float la = fp.dddx.length(), lb = fp.dddy.length();
    const float wide = std::min(3.0f, rho_reach_scale * (la + lb) + m_sun_half_angle);
    if (ray.dir.dot(l) < std::cos(wide))
        return 0.0f;
    const V3f centre = ray.dir + fp.centre_x * fp.dddx + fp.centre_y * fp.dddy;
    if (centre.dot(l) <= 0.0f)
        return 0.0f;
    V3f e1, e2;
    make_basis(l, e1, e2);
    const float cx = centre.dot(e1), cy = centre.dot(e2);
    const float ax = fp.dddx.dot(e1), ay = fp.dddx.dot(e2), bx = fp.dddy.dot(e1),
                by = fp.dddy.dot(e2);
    // A stratum whose directions span more than k_reliable_footprint: the
    // first-order picture has broken down (a grazing view of a rim, a
    // refraction at the critical angle) and the true directions curve far
    // from the parallelogram. The sun's image through such a path is
    // stretched thin and faint; it is left out rather than guessed (0.04 % of
    // the glint energy of the test scene).
    constexpr float k_reliable_footprint = 0.5f;  // radians
    if (std::max(ax * ax + ay * ay, bx * bx + by * by) > k_reliable_footprint * k_reliable_footprint)
        return 0.0f;
    const float reach = 0.5f * (std::sqrt(ax * ax + ay * ay) + std::sqrt(bx * bx + by * by));
    const float dist = std::sqrt(cx * cx + cy * cy), rho = m_sun_half_angle;
    const float det = ax * by - ay * bx;  // signed area of the parallelogram
    const float area = std::fabs(det), disc = k_pi_f * rho * rho;
    // Adaptive sampling: does the sun disc meet the 2×2 block of strata this
    // sample's stratum starts (a first-pass sample stands for it)? The block
    // is c_b + α·2a + β·2b, c_b = c + (a + b)/2; the disc meets it when its
    // centre lies within the block grown by ρ across each side.
    if (!rng.near_sun && area > 1e-14f) {
        const float bcx = cx + 0.5f * (ax + bx), bcy = cy + 0.5f * (ay + by);
        const float alpha = (-bcx * by + bcy * bx) / (2.0f * det),
                    beta = (-ax * bcy + ay * bcx) / (2.0f * det);
        const float grow_a = rho * std::sqrt(bx * bx + by * by) / (2.0f * area),
                    grow_b = rho * std::sqrt(ax * ax + ay * ay) / (2.0f * area);
        if (std::fabs(alpha) <= 0.5f + grow_a && std::fabs(beta) <= 0.5f + grow_b)
            rng.near_sun = true;
    } else if (dist <= rho + 2.0f * reach) {
        rng.near_sun = true;
    }
    if (dist > rho + reach)
        return 0.0f;
    if (!(area > 1e-14f))
        return dist <= rho ? 1.0f : 0.0f;
    constexpr int k_n = 8;
    int inside = 0;
    if (area >= disc) {
        // Points of the disc (equal-area rings × sectors) inside the parallelogram.
        for (int i = 0; i < k_n; ++i)
            for (int j = 0; j < k_n; ++j) {
                const float r = rho * std::sqrt((i + 0.5f) / k_n);
                const float phi = 2 * k_pi_f * (j + 0.5f) / k_n;
                const float qx = r * std::cos(phi) - cx, qy = r * std::sin(phi) - cy;
                const float alpha = (qx * by - qy * bx) / det, beta = (ax * qy - ay * qx) / det;
                inside += std::fabs(alpha) <= 0.5f && std::fabs(beta) <= 0.5f;
            }
        return float(inside) / (k_n * k_n) * disc / area;
    }
    // Points of the parallelogram inside the disc.
    for (int i = 0; i < k_n; ++i)
        for (int j = 0; j < k_n; ++j) {
            const float alpha = (i + 0.5f) / k_n - 0.5f, beta = (j + 0.5f) / k_n - 0.5f;
            const float px = cx + alpha * ax + beta * bx, py = cy + alpha * ay + beta * by;
            inside += px * px + py * py <= rho * rho;
        }
    return float(inside) / (k_n * k_n);
}

V3f
Renderer::escape_radiance(const PathRay& ray, PathKind kind, Sampler& rng) const
{
    if (kind == PathKind::Lighting)
        return sky_radiance(ray.dir, ray.fp.lighting_radius);
    const float radius = m_settings.env_filter ? ray.fp.cone_radius() : 0.0f;
    V3f L = m_env.lookup(ray.dir, radius);
    if (m_settings.sun_in_env && m_sun_half_angle > 0.0f)
        L += m_sun_radiance
             * sun_fraction(m_settings.env_filter ? ray : PathRay { ray.org, ray.dir, {} }, rng);
    return L;
}

float
Renderer::specular_pow(float k, const V3f& n, const V3f& to_viewer) const
{
    if (k <= 0.0f)
        return 0.0f;
    const V3f h = (m_sundir + to_viewer).normalized();
    return std::pow(std::max(0.0f, n.dot(h)), m_alpha);
}

V3f
Renderer::caustic_at(const V3f& p, bool wet) const
{
    double sx, sy;
    if (!m_settings.caustics || !m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return V3f(0);
    const double fx = sx - 0.5, fy = sy - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f sum(0);
    float wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int x = x0 + dx, y = y0 + dy;
            if (x < 0 || y < 0 || x >= m_width || y >= m_height)
                continue;
            const size_t i = size_t(y) * m_width + x;
            if (m_pix_a[i] <= 0.0f || bool(m_pix_wet[i]) != wet)
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            sum += w * m_pix_caustic[i];
            wsum += w;
        }
    return wsum > 0 ? sum / wsum : V3f(0);
}

bool
Renderer::sky_wet_at(const V3f& p, V3f& e_sky) const
{
    // Bilinear between the map's nodes (every k_water_step pixels) around
    // the point, over those that are under water.
    double sx, sy;
    if (m_sky_wet.empty() || !m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return false;
    const double fx = (sx - 0.5) / k_water_step, fy = (sy - 0.5) / k_water_step;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f sum(0);
    float wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int gx = x0 + dx, gy = y0 + dy;
            if (gx < 0 || gy < 0 || gx >= m_water_nx || gy >= m_water_ny)
                continue;
            const size_t k = size_t(gy) * m_water_nx + gx;
            if (!m_sky_wet_ok[k])
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            sum += w * m_sky_wet[k];
            wsum += w;
        }
    if (!(wsum > 1e-3f))
        return false;
    e_sky = sum / wsum;
    return true;
}

void
Renderer::water_pass(DropletRenderStats& stats)
{
    // The light the water surface traps on the leaf under a droplet, on nodes
    // every k_water_step pixels whose proxy point is under water. From each
    // node q, N cosine-distributed lighting paths (a Hammersley set rotated
    // per node) give the sky through the water surface D_sky(q) = (π/N)·Σ L,
    // and list the paths the surface sends back to the leaf at q_r with
    // throughput w_r: the leaf there reflects (a/π)·E(q_r), so
    //   E(q) = D(q) + Σ_r (w_r/N)·a(q_r)·E(q_r),
    // a fixed point found by iteration (the operator's norm is ≤ a·R̄_int < 1).
    // It is solved for the sky (the map the camera reads) and for the sun,
    // whose first arrival D_sun is the photons' caustic under water: what the
    // trapping adds to it, E_sun − D_sun, is smooth (diffuse light), so it is
    // added to the caustic of the wet pixels from the nodes bilinearly.
    if (!m_settings.caustics || m_droplets.empty())
        return;
    m_water_nx = (m_width + k_water_step - 1) / k_water_step;
    m_water_ny = (m_height + k_water_step - 1) / k_water_step;
    const size_t nodes = size_t(m_water_nx) * m_water_ny;
    // A node stands for the k_water_step² block of pixels at its corner; it is
    // under water when one of them is (so every wet pixel has a node).
    std::vector<uint32_t> wet;  // node index
    std::vector<size_t> pixel_of(nodes, 0), first_wet(nodes, 0);
    for (int gy = 0; gy < m_water_ny; ++gy)
        for (int gx = 0; gx < m_water_nx; ++gx) {
            const size_t k = size_t(gy) * m_water_nx + gx;
            pixel_of[k] = size_t(gy * k_water_step) * m_width + size_t(gx * k_water_step);
            bool any = false;
            for (int dy = 0; dy < k_water_step && !any; ++dy)
                for (int dx = 0; dx < k_water_step && !any; ++dx) {
                    const int x = gx * k_water_step + dx, y = gy * k_water_step + dy;
                    if (x >= m_width || y >= m_height)
                        continue;
                    const size_t i = size_t(y) * m_width + x;
                    if (m_pix_wet[i] && m_pix_a[i] > 0.0f)
                        any = true, first_wet[k] = i;
                }
            if (any)
                wet.push_back(uint32_t(k));
        }
    if (wet.empty())
        return;
    const int rays = std::max(1, int(std::lround(m_settings.water_rays * m_sample_scale)));
    std::vector<V3f> direct(nodes, V3f(0));
    std::vector<std::vector<std::pair<uint32_t, float>>> returns(wet.size());
    tbb::parallel_for(tbb::blocked_range<size_t>(0, wet.size(), 16), [&](const auto& r) {
        for (size_t j = r.begin(); j != r.end(); ++j) {
            // The node stands for the wet pixels of its k_water_step² block:
            // its paths start from them in turn, so a block on a contact line
            // weighs its rim pixels (where the surface traps most) by area.
            const size_t i = pixel_of[wet[j]];
            size_t starts[k_water_step * k_water_step];
            int count = 0;
            for (int dy = 0; dy < k_water_step; ++dy)
                for (int dx = 0; dx < k_water_step; ++dx) {
                    const size_t x = i % m_width + dx, y = i / m_width + dy;
                    if (x < size_t(m_width) && y < size_t(m_height)) {
                        const size_t q = y * m_width + x;
                        if (m_pix_wet[q] && m_pix_a[q] > 0.0f)
                            starts[count++] = q;
                    }
                }
            Sampler rng { m_settings.seed, uint64_t(i), 0x7761746572ULL << 24 };
            rng.water_returns = &returns[j];
            const float rot1 = rng.next(), rot2 = rng.next();
            V3f sum(0);
            for (int k = 0; k < rays; ++k) {
                float u1 = (float(k) + 0.5f) / float(rays) + rot1;
                float u2 = radical_inverse2(uint32_t(k)) + rot2;
                u1 -= std::floor(u1);
                u2 -= std::floor(u2);
                const size_t q = starts[k % count];
                const PathRay ray { offset_ray_origin(m_pix_p[q], m_pix_n[q]),
                                    sample_cosine(m_pix_n[q], u1, u2), {} };
                sum += trace(ray, m_settings.ior, 1, 1.0f, 1, PathKind::Lighting, rng);
            }
            direct[wet[j]] = sum * (k_pi_f / float(rays));
        }
    });
    m_sky_wet_ok.assign(nodes, 0);
    for (uint32_t k : wet)
        m_sky_wet_ok[k] = 1;
    // The node a return lands on: the nearest one under water, else the node
    // the path left (outside the image, or a sliver between nodes).
    auto node_of = [&](uint32_t pixel, uint32_t from) -> uint32_t {
        if (pixel == uint32_t(-1))
            return from;
        const int x = int(pixel % uint32_t(m_width)), y = int(pixel / uint32_t(m_width));
        const int gx = x / k_water_step, gy = y / k_water_step;  // the block it lies in
        const uint32_t k = uint32_t(gy * m_water_nx + gx);
        return m_sky_wet_ok[k] ? k : from;
    };
    for (size_t j = 0; j < wet.size(); ++j)
        for (auto& ret : returns[j])
            ret.first = node_of(ret.first, wet[j]);
    // E = D + T·(a ⊙ E) on the wet nodes, by iteration.
    auto solve = [&](const std::vector<V3f>& d) {
        std::vector<V3f> e = d, next(nodes, V3f(0));
        for (int iteration = 0; iteration < 32; ++iteration) {
            std::atomic<bool> moved { false };
            tbb::parallel_for(tbb::blocked_range<size_t>(0, wet.size(), 256), [&](const auto& r) {
                bool local_moved = false;
                for (size_t j = r.begin(); j != r.end(); ++j) {
                    const uint32_t k = wet[j];
                    V3f v = d[k];
                    for (const auto& [target, w] : returns[j])
                        v += (w / float(rays)) * cw_mul(m_pix_albedo[first_wet[target]], e[target]);
                    const V3f change = v - e[k];
                    if (std::max({ std::fabs(change.x), std::fabs(change.y), std::fabs(change.z) })
                        > 1e-6f * std::max({ v.x, v.y, v.z, 1e-12f }))
                        local_moved = true;
                    next[k] = v;
                }
                if (local_moved)
                    moved = true;
            });
            for (uint32_t k : wet)
                e[k] = next[k];
            if (!moved)
                break;
        }
        return e;
    };
    if (m_settings.env_occlusion)
        m_sky_wet = solve(direct);
    // The sun: the caustic under water at the nodes (mean of the node's wet
    // pixels), its trapped part added to every wet pixel.
    std::vector<V3f> sun(nodes, V3f(0));
    for (uint32_t k : wet) {
        const int gx = int(k % uint32_t(m_water_nx)), gy = int(k / uint32_t(m_water_nx));
        V3f sum(0);
        int count = 0;
        for (int dy = 0; dy < k_water_step; ++dy)
            for (int dx = 0; dx < k_water_step; ++dx) {
                const int x = gx * k_water_step + dx, y = gy * k_water_step + dy;
                if (x >= m_width || y >= m_height)
                    continue;
                const size_t i = size_t(y) * m_width + x;
                if (m_pix_wet[i] && m_pix_a[i] > 0.0f)
                    sum += m_pix_caustic[i], ++count;
            }
        sun[k] = count ? sum / float(count) : V3f(0);
    }
    std::vector<V3f> trapped = solve(sun);
    for (uint32_t k : wet)
        trapped[k] -= sun[k];
    double gain[3] = { 0, 0, 0 }, first[3] = { 0, 0, 0 };
    for (int y = 0; y < m_height; ++y)
        for (int x = 0; x < m_width; ++x) {
            const size_t i = size_t(y) * m_width + x;
            if (!m_pix_wet[i] || m_pix_a[i] <= 0.0f)
                continue;
            const float fx = float(x) / k_water_step, fy = float(y) / k_water_step;
            const int x0 = int(fx), y0 = int(fy);
            const float wx = fx - x0, wy = fy - y0;
            V3f sum(0);
            float wsum = 0;
            for (int dy = 0; dy < 2; ++dy)
                for (int dx = 0; dx < 2; ++dx) {
                    const int gx = x0 + dx, gy = y0 + dy;
                    if (gx >= m_water_nx || gy >= m_water_ny)
                        continue;
                    const size_t k = size_t(gy) * m_water_nx + gx;
                    if (!m_sky_wet_ok[k])
                        continue;
                    const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
                    sum += w * trapped[k];
                    wsum += w;
                }
            if (wsum > 1e-3f) {
                const V3f add = sum / wsum;
                for (int c = 0; c < 3; ++c)
                    gain[c] += add[c], first[c] += m_pix_caustic[i][c];
                m_pix_caustic[i] += add;
            }
        }
    for (int c = 0; c < 3; ++c)
        stats.sun_trapped_fraction[c] = first[c] > 0 ? gain[c] / first[c] : 0.0;
    stats.wet_pixels = wet.size();
    stats.water_rays = rays;
}

float
Renderer::sun_visibility(const V3f& p, const V3f& n, Sampler& rng, bool under_water) const
{
    const float u1 = rng.next(), u2 = rng.next();
    if (!m_settings.shadows)
        return 1.0f;
    if (under_water)
        return 0.0f;
    const V3f dir = sample_cone(m_sundir, m_sun_half_angle, u1, u2);
    return occluded(m_scene_drops, offset_ray_origin(p, n), dir) ? 0.0f : 1.0f;
}

V3f
Renderer::env_delta(const V3f& p, const V3f& n, int px, int py, Sampler& rng) const
{
    // ΔE_env = Σ_j ∫_{cone of droplet j} (L_through − L_sky)(n·ω) dω over the
    // droplets whose sky-light box holds this pixel, with directions of a
    // Hammersley set over the cone of its bounding sphere (pdf 1/Ω_j),
    // randomly rotated per pixel and droplet (Cranley–Patterson): stratified
    // for any count, and the count grows with spp so the error falls with it.
    // A ray that meets another droplet first belongs to that droplet's cone,
    // so nothing counts twice. L_through is a lighting path (it sees the same
    // sky as L_sky), so a droplet only changes E_sky by what it blocks,
    // reflects and refracts.
    V3f delta(0);
    if (!m_settings.env_occlusion || m_tile_droplets.empty())
        return delta;
    const int tx = std::clamp(px / k_tile, 0, m_tiles_x - 1),
              ty = std::clamp(py / k_tile, 0, m_tiles_y - 1);
    const V3f org = offset_ray_origin(p, n);
    const int count = m_cone_rays;
    for (int j : m_tile_droplets[size_t(ty) * m_tiles_x + tx]) {
        const std::array<int, 4>& box = m_env_box[j];
        if (px < box[0] || px > box[2] || py < box[1] || py > box[3])
            continue;  // outside this droplet's sky-light footprint
        const V3f to_centre = m_sphere_centre[j] - p;
        const float d = to_centre.length(), R = m_sphere_radius[j];
        if (d <= R * 1.0001f)
            continue;  // inside the bounding sphere: no cone (under water is handled apart)
        const V3f axis = to_centre / d;
        const float sin_max = R / d, cos_max = std::sqrt(std::max(0.0f, 1 - sin_max * sin_max));
        if (axis.dot(n) < -sin_max)
            continue;  // the droplet is entirely below this point's horizon
        const float solid_angle = 2.0f * k_pi_f * (1.0f - cos_max);
        // Rays in proportion to what the droplet can change: the full count
        // from (R/d)² ≥ 0.1 (d ≤ 3.2 R) down to one ray for distant droplets.
        const int rays = std::clamp(int(std::ceil(count * sin_max * sin_max / 0.1f)), 1, count);
        const float rot1 = rng.next(), rot2 = rng.next();
        const float half_angle = std::asin(std::min(1.0f, sin_max));
        const float sample_radius = std::sqrt(solid_angle / (k_pi_f * float(rays)));
        for (int k = 0; k < rays; ++k) {
            float u1 = (float(k) + 0.5f) / float(rays) + rot1;
            float u2 = radical_inverse2(uint32_t(k)) + rot2;
            u1 -= std::floor(u1);
            u2 -= std::floor(u2);
            const V3f dir = sample_cone(axis, half_angle, u1, u2);
            const float cos_n = dir.dot(n);
            if (cos_n <= 0.0f)
                continue;
            const Hit h = intersect(m_scene_drops, org, dir);
            if (!h.valid || h.geom != unsigned(1 + j))
                continue;
            // caustics=0: no light reaches the proxy through the droplets at all
            // (as a renderer whose glass blocks shadow rays, e.g. Cycles without
            // caustics), so the sky seen through a droplet is lost too.
            PathRay ray { org, dir, {} };
            ray.fp.lighting_radius = sample_radius;
            const V3f through = !m_settings.caustics ? V3f(0)
                                : m_settings.dispersion
                                    ? trace_dispersive(ray, PathKind::Lighting, rng, &h)
                                    : trace(ray, m_settings.ior, 0,
                                            std::min(1.0f, m_settings.cutoff / 0.05f), 0,
                                            PathKind::Lighting, rng, &h);
            delta += (solid_angle * cos_n / rays) * (through - sky_radiance(dir, sample_radius));
        }
    }
    return delta;
}

V3f
Renderer::sky_under_water(const V3f& p, const V3f& n, int depth, float weight, float ior,
                          Sampler& rng) const
{
    // E_w = ∫ L_in(ω)(n·ω) dω over the hemisphere in the water, L_in the
    // radiance arriving from ω: sky through the water surface (Fresnel; its
    // radiance ×n² in water, on a cone narrowed to the critical angle) or,
    // after an internal reflection (total past 48.6°), the leaf's own light
    // coming back — the trapping that makes wet surfaces dark and saturated
    // (Lekner & Dorf 1988). One direction with pdf cos θ/π: E_w ≈ π·L_in.
    float u1, u2;
    rng.next2(u1, u2);
    const V3f dir = sample_cosine(n, u1, u2);
    const PathRay ray { offset_ray_origin(p, n), dir, {} };
    return k_pi_f * trace(ray, ior, depth + 1, weight, 1, PathKind::Lighting, rng);
}

Renderer::ProxyPoint
Renderer::proxy_point_at_hit(const Hit& h) const
{
    const uint32_t* tri = &m_proxy_indices[3 * size_t(h.prim)];
    const float w = 1.0f - h.u - h.v;
    ProxyPoint pt;
    V3f ng;
    surface(h, pt.p, ng, pt.n);
    pt.albedo = V3f(0);
    const float bw[3] = { w, h.u, h.v };
    for (int c = 0; c < 3; ++c) {
        pt.albedo += bw[c] * load3(&m_proxy_albedo[3 * tri[c]]);
        pt.k += bw[c] * m_proxy_k[tri[c]];
    }
    return pt;
}

bool
Renderer::proxy_point_under(const V3f& p, ProxyPoint& out) const
{
    double sx, sy;
    if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return false;
    const double fx = sx - 0.5, fy = sy - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f n(0), albedo(0);
    float k = 0, wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int x = x0 + dx, y = y0 + dy;
            if (x < 0 || y < 0 || x >= m_width || y >= m_height)
                continue;
            const size_t i = size_t(y) * m_width + x;
            if (m_pix_a[i] <= 0.0f)
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            n += w * m_pix_n[i];
            albedo += w * m_pix_albedo[i];
            k += w * m_pix_k[i];
            wsum += w;
        }
    if (!(wsum > 0) || n.length() < 1e-6f)
        return false;
    out.p = p;
    out.n = n.normalized();
    out.albedo = albedo / wsum;
    out.k = k / wsum;
    return true;
}

V3f
Renderer::proxy_radiance(ProxyPoint pt, const V3f& dir, bool under_water, PathKind kind, int depth,
                         float weight, Sampler& rng) const
{
    // A point of the proxy seen through (or reflected by) a droplet: the same
    // shading with interpolated albedo/normal and traced visibility.
    if (pt.n.dot(dir) > 0.0f)
        pt.n = -pt.n;  // seen from behind: shade the side facing the ray
    const V3f &p = pt.p, &n = pt.n, &albedo = pt.albedo;
    const float k = pt.k;
    const float vis = sun_visibility(p, n, rng, under_water);
    const float n_dot_l = std::max(0.0f, n.dot(m_sundir));
    const float spec = specular_pow(k, n, -dir);
    if (!under_water) {
        // In air (seen in a reflection, or reached by a lighting path after it
        // left the water): sun, caustic and the unoccluded sky.
        return shade_proxy(albedo, k, n_dot_l, spec, m_esun, vis, caustic_at(p, false),
                           sky_irradiance(n), V3f(0));
    }
    // Under water the direct sun is the caustic E_c (photons through the
    // water, with what the surface traps of it); the camera sees it, a
    // lighting path does not (see PathKind). The sky light: traced through
    // the water surface (sky_under_water); with env_occlusion=0 the
    // unoccluded E_sky as in I_naug; with caustics=0 the droplet blocks it.
    const V3f e_caustic = kind == PathKind::Camera ? caustic_at(p, true) : V3f(0);
    V3f e_sky(0);
    if (rng.water_returns && kind == PathKind::Lighting) {
        // Gathering the map: this path came back to the leaf under water.
        double sx, sy;
        if (m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy)) {
            const int ix = std::clamp(int(std::floor(sx)), 0, m_width - 1),
                      iy = std::clamp(int(std::floor(sy)), 0, m_height - 1);
            rng.water_returns->push_back({ uint32_t(size_t(iy) * m_width + ix), weight });
        } else {
            rng.water_returns->push_back({ uint32_t(-1), weight });
        }
        return V3f(0);
    }
    if (!m_settings.env_occlusion) {
        e_sky = sky_irradiance(n);
    } else if (m_settings.caustics && sky_wet_at(p, e_sky)) {
        // the map (water_pass)
    } else if (m_settings.caustics && depth < m_settings.max_depth) {
        // No map here (outside the image): the path goes on with the leaf's
        // albedo (Russian roulette under `cutoff`).
        ++m_water_fallbacks;
        float next = weight * std::max({ albedo.x, albedo.y, albedo.z });
        float scale = 1.0f;
        if (next < m_settings.cutoff) {
            const float q = next / m_settings.cutoff;
            if (q > 0.0f && rng.next() < q) {
                scale = 1.0f / q;
                next = m_settings.cutoff;
            } else {
                next = 0.0f;
            }
        }
        if (next > 0.0f)
            e_sky = scale * sky_under_water(p, n, depth, next, m_settings.ior, rng);
    }
    return shade_proxy(albedo, k, n_dot_l, spec, m_esun, vis, e_caustic, e_sky, V3f(0));
}

void
Renderer::surface_differentials(const Hit& h, const PathRay& ray, const V3f& p, const V3f& ng,
                                const V3f& ns, V3f dp[2], V3f dn[2]) const
{
    // The offset rays o + do + t(d + dd) meet the tangent plane n_g·(x − p) = 0
    // at p + dp; barycentric changes (du, dv) from dp = du·e1 + dv·e2 (least
    // squares in the triangle's plane); the interpolated vertex normal changes
    // by du(n1 − n0) + dv(n2 − n0), normalised to first order.
    const DropletGeometry& d = m_droplets[h.geom - 1];
    const uint32_t* tri = &d.indices[3 * size_t(h.prim)];
    const V3f p0 = load3(&d.positions[3 * tri[0]]), p1 = load3(&d.positions[3 * tri[1]]),
              p2 = load3(&d.positions[3 * tri[2]]);
    const V3f n0 = load3(&d.normals[3 * tri[0]]), n1 = load3(&d.normals[3 * tri[1]]),
              n2 = load3(&d.normals[3 * tri[2]]);
    const V3f e1 = p1 - p0, e2 = p2 - p0;
    const float a11 = e1.dot(e1), a12 = e1.dot(e2), a22 = e2.dot(e2);
    const float det = a11 * a22 - a12 * a12;
    const V3f raw = (1.0f - h.u - h.v) * n0 + h.u * n1 + h.v * n2;
    const float raw_len = raw.length();
    const V3f offsets_o[2] = { ray.fp.dodx, ray.fp.dody }, offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
    for (int k = 0; k < 2; ++k) {
        const V3f o = ray.org + offsets_o[k], dir = ray.dir + offsets_d[k];
        const float denom = ng.dot(dir);
        dp[k] = std::fabs(denom) > 1e-12f ? o + (ng.dot(p - o) / denom) * dir - p : V3f(0);
        dn[k] = V3f(0);
        if (std::fabs(det) > 0.0f && raw_len > 1e-12f) {
            const float b1 = e1.dot(dp[k]), b2 = e2.dot(dp[k]);
            const float du = (a22 * b1 - a12 * b2) / det, dv = (a11 * b2 - a12 * b1) / det;
            const V3f draw = du * (n1 - n0) + dv * (n2 - n0);
            dn[k] = (draw - draw.dot(ns) * ns) / raw_len;
        }
        if (!finite3(dp[k]) || !finite3(dn[k]))
            dp[k] = dn[k] = V3f(0);
    }
}

V3f
Renderer::trace(PathRay ray, float ior, int depth, float weight, int inside, PathKind kind,
                Sampler& rng, const Hit* known) const
{
    for (;;) {
        // In water the next surface is a droplet's (its base lies on the
        // proxy and is handled below), so the small droplet scene suffices.
        const Hit h = known ? *known
                            : intersect(inside > 0 ? m_scene_drops : m_scene_all, ray.org, ray.dir);
        known = nullptr;
        if (!h.valid)
            return escape_radiance(ray, kind, rng);
        if (h.geom == k_proxy_geom)
            return proxy_radiance_at_hit(h, ray.dir, inside > 0, kind, depth, weight, rng);
        const DropletGeometry& d = m_droplets[h.geom - 1];
        V3f p, ng, ns;
        surface(h, p, ng, ns);
        const bool entering = ray.dir.dot(ng) < 0.0f;
        if (d.is_base[h.prim] && entering) {
            // A base met from below: the ray starts on the leaf under this
            // droplet (the water map's paths). The leaf,
            // not the base, is the boundary of the water there.
            ray.org = offset_ray_origin(p, -ng);
            ray.fp.dodx += ray.fp.dddx * h.t;  // a straight segment: origins move with t
            ray.fp.dody += ray.fp.dddy * h.t;
            continue;
        }
        if (!entering && inside == 0)
            inside = 1;  // the ray started in water (e.g. a proxy point under a droplet)
        if (inside > 0 && d.is_base[h.prim]) {
            // The droplet's base lies on the proxy: under water we see the leaf.
            // Its pixel's data where the base point is in the image, else the
            // proxy mesh below.
            ProxyPoint leaf;
            if (proxy_point_under(p, leaf))
                return proxy_radiance(leaf, ray.dir, true, kind, depth, weight, rng);
            const Hit proxy_hit
                = intersect(m_scene_proxy, ray.org - ray.dir * 1e-4f, ray.dir, h.t + 2e-4f);
            if (proxy_hit.valid)
                return proxy_radiance_at_hit(proxy_hit, ray.dir, true, kind, depth, weight, rng);
            // no proxy below: the base behaves as a water–air interface
        }
        V3f dp[2] = { V3f(0), V3f(0) }, dn[2] = { V3f(0), V3f(0) };
        if (ray.fp.valid)
            surface_differentials(h, ray, p, ng, ns, dp, dn);
        // Overlapping droplets: water to water, no interface.
        if ((entering && inside > 0) || (!entering && inside > 1)) {
            inside += entering ? 1 : -1;
            ray.org = offset_ray_origin(p, entering ? -ng : ng);
            ray.fp.dodx = dp[0], ray.fp.dody = dp[1];
            continue;
        }
        if (depth >= m_settings.max_depth)
            return escape_radiance(ray, kind, rng);
        const float eta_i = entering ? 1.0f : ior, eta_t = entering ? ior : 1.0f;
        const V3f ng_in = entering ? ng : -ng;  // geometric normal on the incident side
        V3f n = ns;
        if (n.dot(ng_in) < 0.0f) {
            n = -n;
            dn[0] = -dn[0], dn[1] = -dn[1];
        }
        const V3f& dir = ray.dir;
        const float cos_i = std::max(0.0f, -dir.dot(n));
        const float R = fresnel_dielectric(cos_i, eta_i, eta_t);
        V3f result(0);
        // A branch whose throughput falls under `cutoff` goes on with
        // probability throughput/cutoff and its weight divided by that
        // (Russian roulette: unbiased, and few rays are spent on faint light).
        auto keep = [&](float& branch, float w) {
            if (w > m_settings.cutoff)
                return true;
            if (w <= 0.0f)
                return false;
            const float q = w / m_settings.cutoff;
            if (rng.next() >= q)
                return false;
            branch /= q;
            return true;
        };
        // Direction differentials of the two branches (pbrt-v3 §10.1.3):
        // reflection r = d − 2(d·n)n, refraction t = ηd + μn with
        // μ = η cos_i − cos_t, each differentiated along the footprint.
        auto next_footprint = [&](const V3f ddir[2]) {
            Footprint f = ray.fp;
            f.dodx = dp[0], f.dody = dp[1], f.dddx = ddir[0], f.dddy = ddir[1];
            return f;
        };
        float Rw = R;
        // Reflected branch.
        if (keep(Rw, weight * R)) {
            V3f r = reflect(dir, n);
            V3f dr[2] = { V3f(0), V3f(0) };
            const bool bent = r.dot(ng_in) <= 0.0f;
            if (bent)
                r = reflect(dir, ng_in);  // shading normal bent it through the surface
            const V3f& rn = bent ? ng_in : n;
            const V3f offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
            for (int k = 0; k < 2 && ray.fp.valid; ++k) {
                const V3f dnk = bent ? V3f(0) : dn[k];
                dr[k] = offsets_d[k]
                        - 2.0f * ((offsets_d[k].dot(rn) + dir.dot(dnk)) * rn + dir.dot(rn) * dnk);
            }
            result += Rw
                      * trace({ offset_ray_origin(p, ng_in), r, next_footprint(dr) }, ior,
                              depth + 1, weight * Rw, inside, kind, rng);
        }
        // Transmitted branch, T = 1 − R. Radiance crossing into a medium of
        // index η_t is scaled by (η_t/η_i)² (L/η² is invariant along a ray),
        // so what this ray sees is (η_i/η_t)² times what the new ray sees:
        // the factors cancel on a path that goes in and out, and a leaf seen
        // under water keeps its 1/n² (DESIGN note in the README).
        const float T = 1.0f - R;
        float Tw = T;
        if (T > 0.0f && keep(Tw, weight * T)) {
            const float eta = eta_i / eta_t;
            V3f t(0.0f);
            V3f tn = n;
            V3f tdn[2] = { dn[0], dn[1] };
            if (!refract(dir, n, eta, t) || t.dot(ng_in) >= 0.0f) {
                refract(dir, ng_in, eta, t);
                tn = ng_in;
                tdn[0] = tdn[1] = V3f(0);
            }
            if (t.dot(ng_in) < 0.0f) {
                V3f dt[2] = { V3f(0), V3f(0) };
                const float ci = std::max(0.0f, -dir.dot(tn)), ct = std::max(1e-6f, -t.dot(tn));
                const float mu = eta * ci - ct;
                const V3f offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
                for (int k = 0; k < 2 && ray.fp.valid; ++k) {
                    const float dci = -(offsets_d[k].dot(tn) + dir.dot(tdn[k]));
                    const float dct = eta * eta * ci * dci / ct;
                    const float dmu = eta * dci - dct;
                    dt[k] = eta * offsets_d[k] + mu * tdn[k] + dmu * tn;
                }
                const float radiance_scale = eta * eta;
                result += (Tw * radiance_scale)
                          * trace({ offset_ray_origin(p, -ng_in), t, next_footprint(dt) }, ior,
                                  depth + 1, weight * Tw, entering ? inside + 1 : inside - 1,
                                  kind, rng);
            }
        }
        return result;
    }
}

V3f
Renderer::trace_dispersive(const PathRay& ray, PathKind kind, Sampler& rng, const Hit* known) const
{
    static const float ior_rgb[3] = { 1.3315f, 1.3354f, 1.3396f };  // Daimon–Masumura
    V3f out;
    for (int c = 0; c < 3; ++c)
        out[c] = trace(ray, ior_rgb[c], 0, 1.0f, 0, kind, rng, known)[c];
    return out;
}

// --- Photons (caustics) ------------------------------------------------------------

struct PhotonTask {
    int droplet;
    int stratum_count;  // k: the droplet's emitter is a k×k grid of strata
    int first, count;   // photon indices [first, first + count)
};

struct Deposit {
    float x, y;
    V3f power;
    bool wet;  // on the leaf under water
};

struct TaskResult {
    std::vector<Deposit> deposits;
    double entering[3] = { 0, 0, 0 }, deposited[3] = { 0, 0, 0 }, escaped[3] = { 0, 0, 0 },
           lost[3] = { 0, 0, 0 };
};

void
add3(double acc[3], const V3f& v)
{
    for (int c = 0; c < 3; ++c)
        acc[c] += v[c];
}

void
Renderer::photon_pass(DropletRenderStats& stats, const ProgressFn& progress)
{
    if (!m_settings.caustics || m_esun == V3f(0))
        return;
    // Emitters: the disc of radius R perpendicular to the sun that shadows
    // each droplet's bounding sphere, photons on a stratified k×k grid mapped
    // onto it. Each photon carries E_sun·πR²/k² and counts only if its first
    // hit is that droplet, so every sun ray through a droplet is counted once.
    V3f e1, e2;
    make_basis(m_sundir, e1, e2);
    std::vector<PhotonTask> tasks;
    std::vector<float> radius(m_droplets.size());
    std::vector<V3f> centre(m_droplets.size());
    std::vector<int> strata(m_droplets.size());
    const V3f axis = V3f(float(m_camera.world_from_camera[0][2]),
                         float(m_camera.world_from_camera[1][2]),
                         float(m_camera.world_from_camera[2][2]))
                     * -1.0f;  // camera −Z in world
    for (size_t j = 0; j < m_droplets.size(); ++j) {
        centre[j] = m_sphere_centre[j];
        radius[j] = m_sphere_radius[j] * 1.01f + 1e-6f;
        const float depth = std::max(1e-4f, centre[j].dot(axis));
        const double side_pixels = 2.0 * radius[j] / m_camera.pixel_footprint(depth);
        double wanted = m_settings.photons_per_pixel * m_sample_scale * 0.25 * k_pi_f * side_pixels
                        * side_pixels;  // photons_per_pixel on the disc's area
        wanted = std::clamp(wanted, 256.0,
                            std::max(256.0, m_settings.max_photons_per_droplet * m_sample_scale));
        const int k = int(std::ceil(std::sqrt(wanted)));
        strata[j] = k;
        const int total = k * k;
        for (int first = 0; first < total; first += 4096)
            tasks.push_back({ int(j), k, first, std::min(4096, total - first) });
        stats.photons_emitted += size_t(total);
    }
    std::vector<float> power_grid[2];  // deposits on the leaf in air [0], under water [1]
    for (auto& g : power_grid)
        g.assign(size_t(m_width) * m_height * 3, 0.0f);
    const size_t chunk = 256;
    std::vector<TaskResult> results;
    for (size_t start = 0; start < tasks.size(); start += chunk) {
        const size_t end = std::min(tasks.size(), start + chunk);
        results.assign(end - start, TaskResult());
        tbb::parallel_for(tbb::blocked_range<size_t>(start, end, 1), [&](const auto& range) {
            for (size_t ti = range.begin(); ti != range.end(); ++ti) {
                const PhotonTask& task = tasks[ti];
                TaskResult& res = results[ti - start];
                const int j = task.droplet, k = task.stratum_count;
                const float R = radius[j];
                const V3f photon_power = m_esun * (k_pi_f * R * R / float(k * k));
                for (int i = task.first; i < task.first + task.count; ++i) {
                    Sampler rng { m_settings.seed, 0x70686f746f6e0000ULL + uint64_t(j),
                                  uint64_t(i) };
                    const float u1 = (float(i % k) + rng.next()) / float(k);
                    const float u2 = (float(i / k) + rng.next()) / float(k);
                    const V3f to_sun = sample_cone(m_sundir, m_sun_half_angle, rng.next(),
                                                   rng.next());
                    V3f power = photon_power;
                    float ior = m_settings.ior;
                    if (m_settings.dispersion) {
                        static const float ior_rgb[3] = { 1.3315f, 1.3354f, 1.3396f };
                        const int c = i % 3;
                        ior = ior_rgb[c];
                        power = V3f(0);
                        power[c] = 3.0f * photon_power[c];
                    }
                    // The k×k strata mapped onto the disc of radius R (Shirley–
                    // Chiu concentric map: area-preserving, strata stay compact).
                    float dx = 2.0f * u1 - 1.0f, dy = 2.0f * u2 - 1.0f, r = 0, phi = 0;
                    if (std::fabs(dx) > std::fabs(dy))
                        r = dx, phi = 0.25f * k_pi_f * (dy / dx);
                    else if (dy != 0.0f)
                        r = dy, phi = 0.5f * k_pi_f - 0.25f * k_pi_f * (dx / dy);
                    V3f o = centre[j] + m_sundir * (2.0f * R) + (r * R * std::cos(phi)) * e1
                            + (r * R * std::sin(phi)) * e2;
                    V3f dir = -to_sun;
                    int inside = 0;
                    bool first = true, finished = false;
                    for (int depth = 0; depth <= m_settings.max_depth; ++depth) {
                        // First segment: the droplets alone, then the proxy only
                        // up to the hit (it may shade a droplet hanging below it);
                        // in water only droplets can be next (bases lie on the proxy).
                        const Hit h = intersect(first || inside > 0 ? m_scene_drops : m_scene_all,
                                                o, dir);
                        if (first) {
                            if (!h.valid || h.geom != unsigned(1 + j))
                                break;  // direct sun, or another emitter's photon
                            if (occluded(m_scene_proxy, o, dir, h.t))
                                break;  // the proxy shades this droplet
                            add3(res.entering, power);
                            first = false;
                        }
                        if (!h.valid) {
                            add3(res.escaped, power);
                            finished = true;
                            break;
                        }
                        const bool is_proxy = h.geom == k_proxy_geom;
                        // On the proxy only the point matters (it is projected to a
                        // pixel): o + t·d, without the proxy mesh's memory.
                        V3f p = o + h.t * dir, ng(0, 1, 0), ns(0, 1, 0);
                        if (!is_proxy)
                            surface(h, p, ng, ns);
                        const bool entering = !is_proxy && dir.dot(ng) < 0.0f;
                        const bool is_base = !is_proxy && m_droplets[h.geom - 1].is_base[h.prim];
                        if (!is_proxy && !entering && inside == 0)
                            inside = 1;
                        if (is_proxy || (inside > 0 && is_base)) {
                            double sx, sy;
                            add3(res.deposited, power);
                            const bool on_image = m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy);
                            if (on_image)
                                res.deposits.push_back({ float(sx), float(sy), power, inside > 0 });
                            finished = true;
                            break;
                        }
                        if ((entering && inside > 0) || (!entering && inside > 1)) {
                            inside += entering ? 1 : -1;
                            o = offset_ray_origin(p, entering ? -ng : ng);
                            continue;
                        }
                        const float eta_i = entering ? 1.0f : ior, eta_t = entering ? ior : 1.0f;
                        const V3f ng_in = entering ? ng : -ng;
                        V3f n = ns;
                        if (n.dot(ng_in) < 0.0f)
                            n = -n;
                        const float Rf = fresnel_dielectric(std::max(0.0f, -dir.dot(n)), eta_i,
                                                            eta_t);
                        V3f t(0.0f);
                        // Russian roulette on Fresnel: power is kept, the choice is random.
                        const bool can_refract = refract(dir, n, eta_i / eta_t, t)
                                                 && t.dot(ng_in) < 0.0f;
                        if (rng.next() < Rf || !can_refract) {
                            V3f r = reflect(dir, n);
                            if (r.dot(ng_in) <= 0.0f)
                                r = reflect(dir, ng_in);
                            dir = r;
                            o = offset_ray_origin(p, ng_in);
                        } else {
                            dir = t;
                            o = offset_ray_origin(p, -ng_in);
                            inside += entering ? 1 : -1;
                        }
                    }
                    if (!first && !finished)
                        add3(res.lost, power);
                }
            }
        });
        // Merge in task order: deterministic for any thread count.
        for (TaskResult& res : results) {
            for (int c = 0; c < 3; ++c) {
                stats.photon_power_entering[c] += res.entering[c];
                stats.photon_power_deposited[c] += res.deposited[c];
                stats.photon_power_escaped[c] += res.escaped[c];
                stats.photon_power_lost[c] += res.lost[c];
            }
            for (const Deposit& dep : res.deposits) {
                // Bilinear splat of power onto pixel centres: conserves power.
                const float fx = dep.x - 0.5f, fy = dep.y - 0.5f;
                const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
                const float wx = fx - x0, wy = fy - y0;
                for (int dy = 0; dy < 2; ++dy)
                    for (int dx = 0; dx < 2; ++dx) {
                        const int x = std::clamp(x0 + dx, 0, m_width - 1),
                                  y = std::clamp(y0 + dy, 0, m_height - 1);
                        const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
                        float* g = &power_grid[dep.wet][3 * (size_t(y) * m_width + x)];
                        for (int c = 0; c < 3; ++c)
                            g[c] += w * dep.power[c];
                    }
            }
        }
        if (progress)
            progress(0.3 * double(end) / double(tasks.size()));
    }

    // Density estimate, one per region — the leaf under water (wet) and in
    // air (dry) — so that the Gaussian (σ = caustic_radius px) never carries
    // power across a contact line: the bright focus under a droplet stays
    // under it and the direct sun outside gets none of it. Each deposit's
    // kernel is normalised over the covered pixels of its region,
    // E = mask ⊙ G∗(P ⊘ G∗mask), which keeps every photon's power (also at the
    // image border and the proxy's silhouette); then divide by the proxy area
    // each pixel sees.
    const size_t npix = size_t(m_width) * m_height;
    const float sigma = std::max(0.0f, m_settings.caustic_radius);
    const int radius_px = sigma > 0.0f ? std::max(1, int(std::ceil(3.0f * sigma))) : 0;
    std::vector<float> kernel(2 * radius_px + 1, 1.0f);
    if (sigma > 0.0f) {
        float ksum = 0;
        for (int i = -radius_px; i <= radius_px; ++i)
            ksum += kernel[i + radius_px] = std::exp(-0.5f * i * i / (sigma * sigma));
        for (float& v : kernel)
            v /= ksum;
    }
    // Separable Gaussian of a C-channel grid, zero outside the image.
    auto blur = [&](std::vector<float>& grid, int C) {
        if (radius_px == 0)
            return;
        std::vector<float> tmp(grid.size(), 0.0f);
        for (int horizontal = 1; horizontal >= 0; --horizontal) {
            const std::vector<float>& src = horizontal ? grid : tmp;
            std::vector<float>& dst = horizontal ? tmp : grid;
            tbb::parallel_for(0, m_height, [&](int y) {
                for (int x = 0; x < m_width; ++x) {
                    float acc[3] = { 0, 0, 0 };
                    for (int i = -radius_px; i <= radius_px; ++i) {
                        const int sx = horizontal ? x + i : x, sy = horizontal ? y : y + i;
                        if (sx < 0 || sy < 0 || sx >= m_width || sy >= m_height)
                            continue;
                        const float* s = &src[C * (size_t(sy) * m_width + sx)];
                        const float w = kernel[i + radius_px];
                        for (int c = 0; c < C; ++c)
                            acc[c] += w * s[c];
                    }
                    float* o = &dst[C * (size_t(y) * m_width + x)];
                    for (int c = 0; c < C; ++c)
                        o[c] = acc[c];
                }
            });
        }
    };
    std::vector<float> estimate[2];
    for (int wet = 1; wet >= 0; --wet) {  // wet first: what it cannot place goes dry
        std::vector<float> weight(npix, 0.0f);  // G∗mask
        for (size_t i = 0; i < npix; ++i)
            weight[i] = m_pix_a[i] > 0.0f && bool(m_pix_wet[i]) == bool(wet) ? 1.0f : 0.0f;
        const std::vector<float> region = weight;
        blur(weight, 1);
        std::vector<float>& grid = power_grid[wet];
        for (size_t i = 0; i < npix; ++i) {
            float* g = &grid[3 * i];
            if (g[0] == 0.0f && g[1] == 0.0f && g[2] == 0.0f)
                continue;
            if (weight[i] > 1e-6f) {
                for (int c = 0; c < 3; ++c)
                    g[c] /= weight[i];
            } else if (wet) {
                // A wet deposit with no wet pixel within reach (the wet mask
                // missed it): it joins the dry estimate rather than vanish.
                float* d = &power_grid[0][3 * i];
                for (int c = 0; c < 3; ++c)
                    d[c] += g[c], g[c] = 0.0f;
            } else {
                for (int c = 0; c < 3; ++c)
                    g[c] = 0.0f;  // nowhere to go: off the proxy, far from it
            }
        }
        blur(grid, 3);
        for (size_t i = 0; i < npix; ++i)
            for (int c = 0; c < 3; ++c)
                grid[3 * i + c] *= region[i];
        estimate[wet] = std::move(grid);
    }
    const V3f axis_c = axis;
    for (int y = 0; y < m_height; ++y)
        for (int x = 0; x < m_width; ++x) {
            const size_t i = size_t(y) * m_width + x;
            const float* g = &estimate[m_pix_wet[i] ? 1 : 0][3 * i];
            if (m_pix_a[i] <= 0.0f || (g[0] == 0.0f && g[1] == 0.0f && g[2] == 0.0f))
                continue;
            // Proxy area seen by the pixel: A = r²·cos³α / (f²·|n·v|).
            const V3f P = m_pix_p[i];
            const float r = P.length();
            if (r <= 0.0f)
                continue;
            const V3f v = P / r;
            const float cos_alpha = std::max(1e-3f, v.dot(axis_c));
            const float cos_n = std::max(0.05f, std::fabs(m_pix_n[i].dot(v)));
            const float f = float(m_camera.focal_pixels);
            const float area = r * r * cos_alpha * cos_alpha * cos_alpha / (f * f * cos_n);
            m_pix_caustic[i] = V3f(g[0], g[1], g[2]) / area;
            for (int c = 0; c < 3; ++c)
                stats.caustic_power_in_grid[c] += double(g[c]);
        }
}

// --- Footprint and camera pass ---------------------------------------------------

void
Renderer::footprint(std::vector<uint8_t>& mask)
{
    // Per-pixel flags of what can change there (k_fp_*): a camera ray may meet a
    // droplet (its screen box), a shadow ray may meet one (the box of its shadow
    // on the proxy), the sky light changes (the screen box grown by `margin` ×
    // its size), a caustic photon arrived. Each droplet's sky-light box is kept
    // so that ΔE_env only counts the droplets whose box holds the pixel
    // (m_tile_droplets lists them per tile; m_tile_casters lists the droplets
    // that may shade a tile).
    mask.assign(size_t(m_width) * m_height, 0);
    auto& tiles = m_tile_droplets;
    tiles.assign(size_t(m_tiles_x) * m_tiles_y, {});
    m_tile_casters.assign(size_t(m_tiles_x) * m_tiles_y, {});
    m_env_box.assign(m_droplets.size(), { 0, 0, -1, -1 });
    if (m_settings.trace_all) {
        std::fill(mask.begin(), mask.end(), uint8_t(k_fp_camera | k_fp_shadow | k_fp_env));
        for (auto& t : m_tile_casters)
            for (size_t j = 0; j < m_droplets.size(); ++j)
                t.push_back(int(j));
    }
    auto pixel_box = [&](double x0, double y0, double x1, double y1) {
        x0 = std::clamp(x0, -2.0, m_width + 2.0), x1 = std::clamp(x1, -2.0, m_width + 2.0);
        y0 = std::clamp(y0, -2.0, m_height + 2.0), y1 = std::clamp(y1, -2.0, m_height + 2.0);
        return std::array<int, 4> { std::max(0, int(std::floor(x0))),
                                    std::max(0, int(std::floor(y0))),
                                    std::min(m_width - 1, int(std::ceil(x1))),
                                    std::min(m_height - 1, int(std::ceil(y1))) };
    };
    auto fill = [&](const std::array<int, 4>& b, uint8_t flag) {
        for (int y = b[1]; y <= b[3]; ++y)
            for (int x = b[0]; x <= b[2]; ++x)
                mask[size_t(y) * m_width + x] |= flag;
    };
    // The box of each droplet's shadow on the proxy, from a subsample of its
    // vertices (one proxy ray each, away from the sun), droplets in parallel.
    std::vector<std::array<double, 4>> shadow_boxes(m_droplets.size(),
                                                    { 1e30, 1e30, -1e30, -1e30 });
    tbb::parallel_for(size_t(0), m_droplets.size(), [&](size_t j) {
        const DropletGeometry& d = m_droplets[j];
        if (d.behind || !(m_settings.shadows || m_settings.caustics))
            return;
        std::array<double, 4>& b = shadow_boxes[j];
        const size_t step = std::max<size_t>(1, d.vertex_count / 2048);
        for (size_t i = 0; i < d.vertex_count; i += step) {
            const V3f p = load3(&d.positions[3 * i]);
            double sx, sy;
            if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
                continue;
            const Hit h = intersect(m_scene_proxy, p, -m_sundir);
            if (h.valid) {
                const V3f q = p - h.t * m_sundir;
                if (m_camera.project(Imath::V3d(q.x, q.y, q.z), sx, sy))
                    b = { std::min(b[0], sx), std::min(b[1], sy), std::max(b[2], sx),
                          std::max(b[3], sy) };
            }
        }
    });
    for (const DropletGeometry& d : m_droplets) {
        const int j = int(&d - m_droplets.data());
        // The droplet's screen box (from add_droplets) and its shadow's.
        const double x0 = d.screen_x0, y0 = d.screen_y0, x1 = d.screen_x1, y1 = d.screen_y1;
        const bool behind = d.behind;
        const double sx0 = shadow_boxes[j][0], sy0 = shadow_boxes[j][1], sx1 = shadow_boxes[j][2],
                     sy1 = shadow_boxes[j][3];
        auto add_to_tiles = [&](std::vector<std::vector<int>>& list, const std::array<int, 4>& b) {
            if (b[0] > b[2] || b[1] > b[3])
                return;
            for (int ty = b[1] / k_tile; ty <= b[3] / k_tile; ++ty)
                for (int tx = b[0] / k_tile; tx <= b[2] / k_tile; ++tx)
                    list[size_t(ty) * m_tiles_x + tx].push_back(j);
        };
        if (behind) {
            // Around the camera: anything may change anywhere.
            m_env_box[j] = { 0, 0, m_width - 1, m_height - 1 };
            fill(m_env_box[j], k_fp_camera | k_fp_shadow | k_fp_env);
            for (auto& t : tiles)
                t.push_back(j);
            add_to_tiles(m_tile_casters, m_env_box[j]);
            continue;
        }
        if (x1 >= x0) {
            // 3 px: the pixel footprint of a jittered sample plus rounding.
            const std::array<int, 4> screen = pixel_box(x0 - 3, y0 - 3, x1 + 3, y1 + 3);
            fill(screen, k_fp_camera | k_fp_shadow);
            add_to_tiles(m_tile_casters, screen);
            const double grow = m_settings.footprint_margin * std::max(x1 - x0, y1 - y0) + 2.0;
            m_env_box[j] = pixel_box(x0 - grow, y0 - grow, x1 + grow, y1 + grow);
            fill(m_env_box[j], k_fp_env);
            add_to_tiles(tiles, m_env_box[j]);
        }
        if (sx1 >= sx0) {
            const double grow = 0.25 * std::max(sx1 - sx0, sy1 - sy0) + 3.0;
            const std::array<int, 4> shadow_box
                = pixel_box(sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow);
            fill(shadow_box, k_fp_shadow);
            add_to_tiles(m_tile_casters, shadow_box);
        }
    }
    // Every pixel a caustic photon reached.
    for (size_t i = 0; i < mask.size(); ++i)
        if (m_pix_caustic[i] != V3f(0))
            mask[i] |= k_fp_caustic;
}

void
Renderer::camera_pass(DropletRenderResult& out, const ImageBuf& photo, const ProgressFn& progress)
{
    const int W = m_width, H = m_height;
    const size_t n = size_t(W) * H;
    const ImageSpec& ps = photo.spec();
    const int nch = ps.nchannels;
    std::vector<float> photo_px(n * nch);
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, photo_px.data());

    // I_naug everywhere: the proxy shading without droplets (photo off the proxy).
    std::vector<float> naug(photo_px), aug;
    std::vector<V3f> e_env(n, V3f(0));
    std::vector<float> n_dot_l(n, 0), n_dot_h(n, 0);
    // Rows in parallel; the relative-error sums per row, added in row order.
    std::vector<double> row_num(size_t(H), 0.0), row_den(size_t(H), 0.0);
    tbb::parallel_for(0, H, [&](int y) {
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            if (m_pix_a[i] <= 0.0f)
                continue;
            const V3f nn = m_pix_n[i];
            const Imath::V3d centre_dir = m_camera.ray_direction(x + 0.5, y + 0.5);
            const V3f to_viewer(-float(centre_dir.x), -float(centre_dir.y), -float(centre_dir.z));
            e_env[i] = sky_irradiance(nn);
            n_dot_l[i] = std::max(0.0f, nn.dot(m_sundir));
            n_dot_h[i] = specular_pow(m_pix_k[i], nn, to_viewer);
            const V3f L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i], m_esun,
                                      1.0f, V3f(0), e_env[i], V3f(0));
            for (int c = 0; c < 3; ++c) {
                naug[i * nch + c] = L[c];
                if (m_pix_a[i] >= 0.999f) {
                    row_num[size_t(y)] += std::fabs(double(L[c]) - photo_px[i * nch + c]);
                    row_den[size_t(y)] += std::fabs(double(photo_px[i * nch + c]));
                }
            }
        }
    });
    double rel_num = 0, rel_den = 0;
    for (int y = 0; y < H; ++y)
        rel_num += row_num[size_t(y)], rel_den += row_den[size_t(y)];
    out.stats.naug_mean_relative_error = rel_den > 0 ? rel_num / rel_den : 0.0;
    aug = naug;

    m_tiles_x = (W + k_tile - 1) / k_tile;
    m_tiles_y = (H + k_tile - 1) / k_tile;
    std::vector<uint8_t> mask;
    footprint(mask);
    size_t traced = 0;
    for (uint8_t m : mask) {
        traced += m != 0;
        out.stats.camera_region_pixels += (m & k_fp_camera) != 0;
        out.stats.shadow_region_pixels += (m & (k_fp_camera | k_fp_shadow)) != 0;
    }
    out.stats.traced_pixels = traced;
    out.stats.traced_fraction = double(traced) / double(n);

    std::vector<float> coverage(n, 0.0f), shadow(n, 0.0f);
    std::vector<V3f> droplet_rgb(n, V3f(0)), caustic_rad(n, V3f(0));
    const int sx = std::max(1, int(std::lround(std::sqrt(double(std::max(1, m_settings.spp))))));
    const int sy = (std::max(1, m_settings.spp) + sx - 1) / sx;
    const int spp = sx * sy;
    std::atomic<size_t> rows_done { 0 }, rays { 0 };

    // ΔE_env is smooth away from the droplets: it is sampled on a grid of
    // nodes every `env_step` pixels and interpolated bilinearly, except where
    // a node is missing (off the proxy) or the pixel is within 1.25 bounding
    // radii of a droplet (steep there), which are computed at the pixel.
    const int g = std::max(1, m_settings.env_step);
    constexpr float k_near = 1.25f;  // bounding radii
    const int gnx = (W - 1) / g + 1, gny = (H - 1) / g + 1;
    std::vector<V3f> node_delta(size_t(gnx) * gny, V3f(0));
    std::vector<uint8_t> node_ok(size_t(gnx) * gny, 0);
    auto near_droplet = [&](const V3f& p, int px, int py) {
        const int tx = std::clamp(px / k_tile, 0, m_tiles_x - 1),
                  ty = std::clamp(py / k_tile, 0, m_tiles_y - 1);
        for (int j : m_tile_droplets[size_t(ty) * m_tiles_x + tx])
            if ((m_sphere_centre[j] - p).length2()
                < k_near * k_near * m_sphere_radius[j] * m_sphere_radius[j])
                return true;
        return false;
    };
    auto pixel_delta = [&](size_t i, int x, int y) {
        Sampler env_rng { m_settings.seed, uint64_t(i), 0x656e76ULL << 32 };
        return env_delta(m_pix_p[i], m_pix_n[i], x, y, env_rng);
    };
    const bool use_grid = g > 1 && m_settings.env_occlusion;
    const auto grid_t0 = std::chrono::steady_clock::now();
    const size_t grid_r0 = rays_cast();
    if (use_grid) {
        tbb::parallel_for(tbb::blocked_range<int>(0, gny, 1), [&](const tbb::blocked_range<int>& r) {
            for (int gy = r.begin(); gy != r.end(); ++gy)
                for (int gx = 0; gx < gnx; ++gx) {
                    const int x = gx * g, y = gy * g;
                    const size_t i = size_t(y) * W + x;
                    const size_t k = size_t(gy) * gnx + gx;
                    if (m_pix_a[i] <= 0.0f || near_droplet(m_pix_p[i], x, y))
                        continue;
                    node_ok[k] = 1;
                    if (mask[i] & k_fp_env)
                        node_delta[k] = pixel_delta(i, x, y);
                }
        });
    }
    out.stats.sky_grid_seconds
        = std::chrono::duration<double>(std::chrono::steady_clock::now() - grid_t0).count();
    out.stats.sky_grid_rays = rays_cast() - grid_r0;
    auto sky_delta = [&](size_t i, int x, int y) -> V3f {
        if (!(mask[i] & k_fp_env) || !m_settings.env_occlusion)
            return V3f(0);
        if (!use_grid)
            return pixel_delta(i, x, y);
        const int gx = x / g, gy = y / g;
        if (x % g == 0 && y % g == 0 && node_ok[size_t(gy) * gnx + gx])
            return node_delta[size_t(gy) * gnx + gx];
        if (gx + 1 < gnx && gy + 1 < gny && !near_droplet(m_pix_p[i], x, y)) {
            const size_t k00 = size_t(gy) * gnx + gx, k10 = k00 + 1, k01 = k00 + gnx,
                         k11 = k01 + 1;
            if (node_ok[k00] && node_ok[k10] && node_ok[k01] && node_ok[k11]) {
                const float fx = float(x - gx * g) / g, fy = float(y - gy * g) / g;
                return (1 - fy) * ((1 - fx) * node_delta[k00] + fx * node_delta[k10])
                       + fy * ((1 - fx) * node_delta[k01] + fx * node_delta[k11]);
            }
        }
        return pixel_delta(i, x, y);
    };

    // Adaptive sampling: the first pass takes stratum (0, 0) of every 2×2 block
    // of strata; the rest follow only where the first pass disagrees.
    std::vector<int> first_pass, rest_pass;
    const bool adaptive = m_settings.adaptive > 0 && sx >= 2 && sy >= 2;
    for (int s = 0; s < spp; ++s)
        ((s % sx) % 2 == 0 && (s / sx) % 2 == 0 ? first_pass : rest_pass).push_back(s);
    if (first_pass.size() > 64)
        first_pass.resize(0);  // beyond 64 first-pass samples: plain sampling

    // Conservative per-pixel test before any shadow ray: can a ray towards the
    // sun disc from anywhere in this pixel's footprint pass within a droplet's
    // bounding sphere? If not, every sample is lit and no ray is needed.
    const float pixel_angle = float(1.5 / std::max(1e-9, m_camera.focal_pixels));
    const float sin_half = std::sin(m_sun_half_angle);
    auto may_be_shadowed = [&](const V3f& p, int x, int y) {
        if (!m_settings.shadows)
            return false;
        const int tx = std::clamp(x / k_tile, 0, m_tiles_x - 1),
                  ty = std::clamp(y / k_tile, 0, m_tiles_y - 1);
        const float slack = pixel_angle * p.length() * 4.0f;  // footprint of q, generous
        for (int j : m_tile_casters[size_t(ty) * m_tiles_x + tx]) {
            const V3f to_c = m_sphere_centre[j] - p;
            const float R = m_sphere_radius[j];
            const float t = to_c.dot(m_sundir);
            if (t < -(R + slack))
                continue;  // behind the point, away from the sun
            const float dist2 = std::max(0.0f, to_c.length2() - t * t);
            const float reach = R + slack + std::max(0.0f, t) * sin_half * 1.01f;
            if (dist2 <= reach * reach)
                return true;
        }
        return false;
    };

    tbb::parallel_for(tbb::blocked_range<int>(0, H, 1), [&](const tbb::blocked_range<int>& range) {
        for (int y = range.begin(); y != range.end(); ++y) {
            size_t row_rays = 0;
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * W + x;
                const uint8_t flags = mask[i];
                const bool on_proxy = m_pix_a[i] > 0.0f;
                if (!flags || (!on_proxy && !(flags & k_fp_camera)))
                    continue;
                const V3f base(load3(&naug[i * nch]));
                double diff[3] = { 0, 0, 0 }, drop[3] = { 0, 0, 0 };
                double hits = 0, blocked = 0;
                // ΔE_env once per pixel (it is smooth), shared by all samples.
                // Evaluated when a sample first sees the proxy directly (never
                // for pixels whose samples all meet a droplet); its own random
                // stream, so the value does not depend on when.
                bool delta_done = false;
                V3f delta_value(0);
                auto delta = [&]() -> const V3f& {
                    if (!delta_done && on_proxy)
                        delta_value = sky_delta(i, x, y);
                    delta_done = true;
                    return delta_value;
                };
                const V3f nn = m_pix_n[i], pp = m_pix_p[i];
                // E_c where the camera sees the proxy directly: this pixel's,
                // but at a pixel whose centre lies under a droplet's contact
                // line the sample sees the leaf just outside it, in air.
                auto direct_caustic = [&](const V3f& q) {
                    return m_pix_wet[i] ? caustic_at(q, false) : m_pix_caustic[i];
                };
                const uint64_t pixel_shift = mix64(uint64_t(i) ^ (uint64_t(m_settings.seed) << 40));
                const bool camera_rays = flags & k_fp_camera;
                const bool shadow_rays
                    = (flags & (k_fp_camera | k_fp_shadow)) && may_be_shadowed(pp, x, y);
                if (!camera_rays && !shadow_rays) {
                    // No ray can change here but the sky or a caustic: every
                    // sample would give the same value.
                    const V3f L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i],
                                              m_esun, 1.0f, direct_caustic(pp), e_env[i], delta());
                    for (int c = 0; c < 3; ++c)
                        diff[c] = spp * (double(L[c]) - double(base[c]));
                }
                // One camera sample: where it meets the proxy is on the pixel's
                // tangent plane (the PROXY image is the camera's first proxy
                // hit), so the camera ray is tested against the droplets alone.
                struct SampleResult {
                    float hit = 0;          // 1: the sample met a droplet
                    bool near_sun = false;  // a path escaped near the sun disc
                    V3f L { 0 };            // its radiance (the I_naug value where nothing changes)
                    V3f L_drop { 0 };       // the droplet part: L × hit
                    float blocked = 0;      // sun blocked on the proxy part
                    float vis = 1;          // sun visibility of a proxy sample
                };
                const bool edge = m_pix_a[i] < 1.0f;
                auto proxy_point = [&](const V3f& dir, V3f& q, float& t_proxy) {
                    q = pp;
                    t_proxy = k_inf;
                    if (!on_proxy)
                        return;
                    const float dn = dir.dot(nn);
                    const float t = dn != 0.0f ? pp.dot(nn) / dn : -1.0f;
                    const V3f qt = t * dir;
                    if (t > 0.0f && (qt - pp).length() < m_plane_tolerance * pp.length())
                        q = qt, t_proxy = t;
                    else
                        t_proxy = pp.length2() / std::max(1e-20f, dir.dot(pp));
                };
                auto camera_hit = [&](const V3f& dir, V3f& q, float t_proxy) {
                    // Partly covered pixels: some samples miss the proxy and
                    // may see a droplet behind its silhouette.
                    Hit h = edge ? intersect(m_scene_all, V3f(0), dir)
                                 : intersect(m_scene_drops, V3f(0), dir, t_proxy * 1.001f);
                    ++row_rays;
                    if (edge && h.valid && h.geom == k_proxy_geom) {
                        V3f ng, ns;
                        surface(h, q, ng, ns);
                        h.valid = false;
                    }
                    return h;
                };
                // One camera sample s of a gsx × gsy grid of strata.
                auto run_sample = [&](int s, int gsx, int gsy) {
                    SampleResult r;
                    r.L = base;
                    Sampler rng { m_settings.seed, uint64_t(i), uint64_t(s) };
                    // The sample's sky-under-water direction stratum: another
                    // permutation of the strata than its image position's.
                    const uint64_t n_strata = uint64_t(gsx) * gsy;
                    rng.stratum = int((uint64_t(s) * coprime_step(n_strata) + pixel_shift) % n_strata);
                    rng.strata_x = gsx, rng.strata_y = gsy;
                    const float ux = rng.next(), uy = rng.next();
                    const float jx = (float(s % gsx) + ux) / float(gsx);
                    const float jy = (float(s / gsx) + uy) / float(gsy);
                    const Imath::V3d dd = m_camera.ray_direction(x + jx, y + jy);
                    const V3f dir(float(dd.x), float(dd.y), float(dd.z));
                    V3f q;
                    float t_proxy;
                    proxy_point(dir, q, t_proxy);
                    const Hit h = camera_rays ? camera_hit(dir, q, t_proxy) : Hit();
                    if (h.valid) {
                        // The footprint of one stratum: the ray to the next
                        // stratum across (1/gsx) and down (1/gsy).
                        PathRay ray { V3f(0), dir, {} };
                        const Imath::V3d ddx = m_camera.ray_direction(x + jx + 1.0 / gsx, y + jy);
                        const Imath::V3d ddy = m_camera.ray_direction(x + jx, y + jy + 1.0 / gsy);
                        ray.fp.valid = true;
                        ray.fp.dddx = V3f(float(ddx.x), float(ddx.y), float(ddx.z)) - dir;
                        ray.fp.dddy = V3f(float(ddy.x), float(ddy.y), float(ddy.z)) - dir;
                        ray.fp.centre_x = 0.5f - ux, ray.fp.centre_y = 0.5f - uy;
                        r.L = m_settings.dispersion
                                  ? trace_dispersive(ray, PathKind::Camera, rng, &h)
                                  : trace(ray, m_settings.ior, 0, 1.0f, 0, PathKind::Camera, rng,
                                          &h);
                        r.hit = 1;
                        r.L_drop = r.L;
                        r.near_sun = rng.near_sun;
                        return r;
                    }
                    if (!on_proxy)
                        return r;  // not our surface: the photo stays (I_naug)
                    // The proxy seen directly: the pixel's own albedo and normal,
                    // visibility from where this sample meets the proxy.
                    r.vis = shadow_rays ? sun_visibility(q, nn, rng) : 1.0f;
                    r.blocked = 1.0f - r.vis;
                    r.L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i], m_esun,
                                      r.vis, direct_caustic(q), e_env[i], delta());
                    return r;
                };
                int used = spp;
                auto accumulate = [&](const SampleResult& r) {
                    hits += r.hit;
                    blocked += r.blocked;
                    for (int c = 0; c < 3; ++c) {
                        diff[c] += double(r.L[c]) - double(base[c]);
                        drop[c] += r.L_drop[c];
                    }
                };
                if (camera_rays || shadow_rays) {
                    // Adaptive: a first pass of one sample per 2×2 strata block;
                    // if they agree — all on droplets with radiance within
                    // `adaptive` of each other, or all on the proxy with the same
                    // sun visibility — and the pixel's four corners agree too
                    // (no silhouette or shadow edge crosses the pixel), the
                    // first pass is the pixel. Otherwise every sample is taken.
                    const int n_first = adaptive ? int(first_pass.size()) : 0;
                    if (n_first == 0 || edge) {
                        for (int s = 0; s < spp; ++s)
                            accumulate(run_sample(s, sx, sy));
                    } else {
                        std::array<SampleResult, 64> first;
                        int nh = 0, nlit = 0;
                        bool near_sun = false;
                        V3f lo(k_inf), hi(-k_inf), sum(0);
                        for (int k = 0; k < n_first; ++k) {
                            first[k] = run_sample(first_pass[k], sx, sy);
                            nh += first[k].hit > 0.5f;
                            nlit += first[k].vis > 0.5f;
                            near_sun = near_sun || first[k].near_sun;
                            for (int c = 0; c < 3; ++c) {
                                lo[c] = std::min(lo[c], first[k].L[c]);
                                hi[c] = std::max(hi[c], first[k].L[c]);
                            }
                            sum += first[k].L;
                        }
                        // A first-pass sample stands for a 2×2 block of strata:
                        // if its doubled footprint came near the sun disc, a glint
                        // may lie in the strata it did not take.
                        bool agree = false;
                        if (near_sun) {
                            agree = false;
                        } else if (nh == n_first) {
                            const V3f mean = sum / float(n_first);
                            const float scale = std::max(
                                { mean.x, mean.y, mean.z, base.x, base.y, base.z, 1e-6f });
                            agree = std::max({ hi.x - lo.x, hi.y - lo.y, hi.z - lo.z })
                                    <= m_settings.adaptive * scale;
                        } else if (nh == 0) {
                            agree = !on_proxy || nlit == 0 || nlit == n_first;
                        }
                        // The corners: a droplet silhouette or a shadow edge
                        // inside the pixel shows as a disagreement there.
                        for (int k = 0; agree && k < 4; ++k) {
                            const Imath::V3d dd = m_camera.ray_direction(x + (k & 1), y + (k >> 1));
                            const V3f dir(float(dd.x), float(dd.y), float(dd.z));
                            V3f q;
                            float t_proxy;
                            proxy_point(dir, q, t_proxy);
                            const bool hit = camera_rays && camera_hit(dir, q, t_proxy).valid;
                            if (hit != (nh == n_first)) {
                                agree = false;
                                break;
                            }
                            if (!hit && on_proxy && shadow_rays) {
                                Sampler crng { m_settings.seed, uint64_t(i), uint64_t(spp + k) };
                                const float v = sun_visibility(q, nn, crng);
                                agree = (v > 0.5f) == (nlit == n_first);
                            }
                        }
                        for (int k = 0; k < n_first; ++k)
                            accumulate(first[k]);
                        if (agree)
                            used = n_first;
                        else
                            for (int s : rest_pass)
                                accumulate(run_sample(s, sx, sy));
                    }
                }
                for (int c = 0; c < 3; ++c) {
                    float v = float(double(base[c]) + diff[c] / used);
                    if (!std::isfinite(v))
                        v = base[c];
                    aug[i * nch + c] = diff[c] == 0.0 ? base[c] : v;
                    droplet_rgb[i][c] = float(drop[c] / used);
                }
                coverage[i] = float(hits / used);
                shadow[i] = float(blocked / used);
                if (on_proxy)
                    caustic_rad[i] = cw_mul(m_pix_albedo[i], direct_caustic(pp)) * (1.0f / k_pi_f);
            }
            rays += row_rays;
            const size_t done = ++rows_done;
            if (progress && (done % 16 == 0 || done == size_t(H)))
                progress(0.3 + 0.7 * double(done) / double(H));
        }
    });
    out.stats.camera_rays = rays;

    // Images: I_aug / I_naug with the photo's channels, M, and the passes.
    ImageSpec spec(W, H, nch, OIIO::TypeFloat);
    spec.x = ps.x, spec.y = ps.y;
    spec.full_x = ps.full_x, spec.full_y = ps.full_y;
    spec.full_width = ps.full_width, spec.full_height = ps.full_height;
    spec.channelnames = ps.channelnames;
    spec.alpha_channel = ps.alpha_channel;
    out.I_aug.reset(spec);
    out.I_naug.reset(spec);
    out.I_aug.set_pixels(out.I_aug.roi(), OIIO::TypeFloat, aug.data());
    out.I_naug.set_pixels(out.I_naug.roi(), OIIO::TypeFloat, naug.data());
    ImageSpec mspec(W, H, 1, OIIO::TypeFloat);
    mspec.x = ps.x, mspec.y = ps.y;
    mspec.channelnames = { "A" };
    out.M.reset(mspec);
    out.M.set_pixels(out.M.roi(), OIIO::TypeFloat, coverage.data());
    ImageSpec pspec(W, H, 8, OIIO::TypeFloat);
    pspec.x = ps.x, pspec.y = ps.y;
    pspec.channelnames = { "droplets.R", "droplets.G", "droplets.B", "droplets.A",
                           "shadow.Y",   "caustic.R",  "caustic.G",  "caustic.B" };
    std::vector<float> passes(n * 8);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            float* p = &passes[8 * i];
            p[0] = droplet_rgb[i].x, p[1] = droplet_rgb[i].y, p[2] = droplet_rgb[i].z;
            p[3] = coverage[i];
            p[4] = shadow[i];
            p[5] = caustic_rad[i].x, p[6] = caustic_rad[i].y, p[7] = caustic_rad[i].z;
        }
    });
    out.passes.reset(pspec);
    out.passes.set_pixels(out.passes.roi(), OIIO::TypeFloat, passes.data());
}

}  // namespace
}  // namespace render

// --- The C++ form ------------------------------------------------------------------

bool
droplet_render(DropletRenderResult& out, const ImageBuf& photo, const ImageBuf& proxy,
               const ImageBuf& solve, const ImageBuf& env, const MeshList& drops,
               const DropletRenderSettings& settings, std::string* error,
               const ProgressFn& progress)
{
    out = DropletRenderResult();
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    if (!photo.initialized() || !proxy.initialized() || !solve.initialized()
        || !env.initialized())
        return fail("an input image is empty (photo, proxy, solve and env are needed)");
    if (settings.spp < 1)
        return fail("spp=" + std::to_string(settings.spp) + ": at least 1 sample per pixel is needed");
    if (settings.max_depth < 1)
        return fail("depth must be at least 1");
    if (!(settings.ior >= 1.0f) || !std::isfinite(settings.ior))
        return fail("ior must be a finite number ≥ 1");
    if (!std::isfinite(settings.sun_diameter_degrees) || settings.sun_diameter_degrees < 0
        || settings.sun_diameter_degrees > 30)
        return fail("sun_diameter must lie in [0, 30] degrees");

    auto run = [&]() -> bool {
        render::Renderer renderer(settings);
        const auto ts = std::chrono::steady_clock::now();
        if (!renderer.setup(photo, proxy, solve, env, drops, out.warnings, error))
            return false;
        if (!renderer.has_droplets()) {
            if (!drops.empty())
                out.warnings.push_back("no usable droplets: the outputs are the photo");
            out.identity = true;
            out.I_aug.copy(photo, OIIO::TypeFloat);
            out.I_naug.copy(photo, OIIO::TypeFloat);
            ImageSpec mspec(photo.spec().width, photo.spec().height, 1, OIIO::TypeFloat);
            mspec.x = photo.spec().x, mspec.y = photo.spec().y;
            mspec.channelnames = { "A" };
            out.M.reset(mspec, OIIO::InitializePixels::Yes);
            return true;
        }
        renderer.scene_stats(out.stats);
        const auto t0 = std::chrono::steady_clock::now();
        out.stats.setup_seconds = std::chrono::duration<double>(t0 - ts).count();
        const size_t r0 = renderer.rays_cast();
        renderer.photon_pass(out.stats, progress);
        out.stats.photon_rays = renderer.rays_cast() - r0;
        const auto tw = std::chrono::steady_clock::now();
        renderer.water_pass(out.stats);
        out.stats.water_seconds
            = std::chrono::duration<double>(std::chrono::steady_clock::now() - tw).count();
        out.stats.water_rays_cast = renderer.rays_cast() - r0 - out.stats.photon_rays;
        const auto t1 = std::chrono::steady_clock::now();
        renderer.camera_pass(out, photo, progress);
        const auto t2 = std::chrono::steady_clock::now();
        out.stats.photon_seconds = std::chrono::duration<double>(tw - t0).count();
        out.stats.camera_seconds = std::chrono::duration<double>(t2 - t1).count();
        out.stats.total_rays = renderer.rays_cast();
        out.stats.water_fallbacks = renderer.water_fallbacks();
        return true;
    };
    bool ok;
    if (settings.nthreads > 0) {
        tbb::task_arena arena(settings.nthreads);
        arena.execute([&] { ok = run(); });
    } else {
        ok = run();
    }
    if (ok && progress)
        progress(1.0);
    return ok;
}

}  // namespace dfx
