// SPDX-License-Identifier: Apache-2.0
// DropletRender (paper §6, DESIGN.md §3 "DropletRender"): Embree ray tracing
// of water droplets on the proxy geometry of a photograph.
//
// Scene: the proxy as a triangle mesh built from the PROXY image (one vertex
// per covered pixel, two triangles per covered 2×2 quad) carrying the solve's
// albedo texture; the droplets (water, IOR 1.333, optional per-channel
// dispersion); the sun (E_sun, direction, angular diameter); the rescaled
// panorama as environment light.
//
// Proxy shading (DESIGN.md §2 units, the solve's model):
//   L_p = (a/π)·(E_sun·max(n·l,0)·s_sun + E_c + E_env(n) + ΔE_env) + k·(n·h)^α·s_sun·E_sun
// E_env(n): the solve's sky C_p·L_env (sky=solve, default) or the SH
// irradiance of the panorama (dfx:sh9, sky=sh); s_sun: sun visibility traced
// through the droplets; E_c: caustic irradiance from sun photons traced
// through the droplets (density estimate in pixel space); ΔE_env: the change
// of sky irradiance by droplets, ∫ over each droplet's cone of
// (L_through − L_sky)(n·ω) dω, on a grid of nodes away from the droplets.
// Without droplets s_sun = 1, E_c = ΔE_env = 0: that is I_naug.
//
// Water: exact unpolarised Fresnel with deterministic splitting into the
// reflected and refracted branches, total internal reflection, depth cap and
// throughput cut-off; overlapping droplets are one body of water (union).
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/mesh.h>
#include <dfx/operator.h>

namespace dfx {

struct DropletRenderSettings {
    int spp = 16;                  ///< camera samples per pixel (stratified; rounded up to sx·sy)
    float adaptive = 0.15f;        ///< first-pass agreement tolerance (relative); 0: every pixel takes spp
    unsigned seed = 0;             ///< random stream
    int max_depth = 12;            ///< interactions per path (≥ 8 per issue 5)
    float cutoff = 1e-2f;          ///< under this throughput a Fresnel branch goes on by Russian roulette
    float ior = 1.333f;            ///< water
    bool dispersion = false;       ///< per-channel IOR (R 1.3315, G 1.3354, B 1.3396)
    float sun_diameter_degrees = 0.53f;  ///< angular diameter (soft shadows, glints)
    bool caustics = true;          ///< light through the droplets onto the proxy (0: blocked)
    float photons_per_pixel = 12;  ///< photons per pixel² of each droplet's sun cross-section at 16 spp (× spp/16)
    int max_photons_per_droplet = 2000000;  ///< at 16 spp (× spp/16)
    float caustic_radius = 0.8f;   ///< Gaussian σ of the density estimate, pixels
    bool shadows = true;           ///< sun visibility through the droplets
    bool env_occlusion = true;     ///< ΔE_env from cosine rays near droplets
    int env_rays = 4;              ///< cone rays per pixel and nearby droplet for ΔE_env at 16 spp (× spp/16)
    int env_step = 2;              ///< ΔE_env on a grid every env_step pixels, interpolated (1: every pixel)
    int water_rays = 8;            ///< sky-under-water paths per map node (every 2nd pixel) at 16 spp (× spp/16)
    std::string sky = "solve";     ///< unoccluded sky: "solve" (C_p·L_env) or "sh" (panorama SH)
    bool specular = false;         ///< add the solve's k·(n·h)^α term (its albedo texture holds it already)
    bool sun_in_env = true;        ///< escaping rays see the sun disc (glints)
    bool env_filter = true;        ///< camera paths see the panorama and the sun disc averaged over their footprint
    bool trace_all = false;        ///< trace every pixel instead of the footprint (checks)
    float footprint_margin = 1.0f; ///< ΔE_env region: droplet screen box grown by this × its size
    std::vector<float> esun;       ///< override dfx:Esun (3 values) when not empty
    std::vector<float> sundir;     ///< override dfx:sundir (3 values, towards the sun)
    int nthreads = 0;              ///< 0 = all
};

struct DropletRenderStats {
    size_t traced_pixels = 0;
    size_t camera_region_pixels = 0;  ///< where camera rays may meet a droplet
    size_t shadow_region_pixels = 0;  ///< where shadow rays are cast
    double traced_fraction = 0;
    size_t droplets = 0, droplet_triangles = 0, proxy_triangles = 0;
    size_t photons_emitted = 0;
    double photon_power_entering[3] = { 0, 0, 0 };   ///< sun power that hit a droplet first (W-ish units)
    double photon_power_deposited[3] = { 0, 0, 0 };  ///< reached the proxy
    double sun_trapped_fraction[3] = { 0, 0, 0 };    ///< sun light the water traps on the leaf under droplets / its first arrival
    double photon_power_escaped[3] = { 0, 0, 0 };    ///< left to the environment
    double photon_power_lost[3] = { 0, 0, 0 };       ///< depth cap
    double caustic_power_in_grid[3] = { 0, 0, 0 };   ///< Σ E_c·area over the image (after the estimate)
    double naug_mean_relative_error = 0;             ///< |I_naug − photo| / photo on proxy pixels
    size_t camera_rays = 0;                          ///< rays cast for camera samples
    size_t total_rays = 0;                           ///< every Embree query (camera, paths, shadow, sky, photons)
    size_t bad_env_texels = 0;
    double setup_seconds = 0, photon_seconds = 0, camera_seconds = 0;
    double sky_grid_seconds = 0;                     ///< part of camera_seconds: ΔE_env grid nodes
    size_t photon_rays = 0, sky_grid_rays = 0;       ///< Embree queries of those phases
    size_t wet_pixels = 0;            ///< sky-under-water map nodes (every 2nd pixel) under water
    double water_seconds = 0;         ///< the sky-under-water map
    size_t water_rays_cast = 0;       ///< its Embree queries
    size_t water_fallbacks = 0;       ///< leaf points under water off the map (traced on the spot)
    int water_rays = 0;               ///< sky-under-water paths per wet pixel (after spp scaling)
};

/// Everything the renderer produces. I_aug / I_naug have the photo's channels
/// (first three rendered, any further ones copied); M has one channel "A";
/// `passes` is the compositor's layer set (see README "Passes").
struct DropletRenderResult {
    OIIO::ImageBuf I_aug, I_naug, M, passes;
    DropletRenderStats stats;
    std::vector<std::string> warnings;
    bool identity = false;  ///< no droplets: the outputs are the photo itself
};

/// Render. `photo` scene-linear colour, `proxy` PROXY layout, `solve` SOLVE
/// layout (albedo.*, specular.k, dfx:Esun, dfx:sundir), `env` the rescaled
/// lat-long panorama (dfx:sh9 used when present). Returns false with `error`
/// naming the input and the cause. Never produces NaN.
bool droplet_render(DropletRenderResult& out, const OIIO::ImageBuf& photo,
                    const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& solve,
                    const OIIO::ImageBuf& env, const MeshList& drops,
                    const DropletRenderSettings& settings, std::string* error,
                    const ProgressFn& progress = {});

class DropletRenderOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
             std::vector<Item>& outputs) const override;
};

}  // namespace dfx
