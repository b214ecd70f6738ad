// SPDX-License-Identifier: Apache-2.0
// DropletRender (paper §6; plugins/dropletrender/README.md "The maths"):
// Embree ray tracing of water droplets on the proxy geometry of a photograph.
//
// Scene: the proxy as a triangle mesh built from the PROXY image (one vertex
// per covered pixel, two triangles per covered 2×2 quad) carrying the solve's
// albedo texture; the droplets (water, IOR 1.333, optional per-channel
// dispersion); the sun (E_sun, direction, angular diameter); the rescaled
// panorama as environment light.
//
// Proxy shading (the shading model of docs/design.md §1), a leaf point in air:
//   L = (a/π)·(E_sun·max(n·l,0)·s_sun + E_c + E_sky(n) + ΔE_sky) + k·(n·h)^α·s_sun·E_sun
// and under a droplet (in the water): L_w = (a/π)·(E_c + E_w,sky), seen from
// air as T·L_w/n². E_sky: the solve's sky C_p·L_env (sky=solve, default) or
// the panorama's (sky=sh); s_sun: sun visibility traced through the droplets;
// E_c: caustic irradiance from sun photons through the droplets, with what
// the water surface traps; ΔE_sky: the change of sky irradiance by droplets;
// E_w,sky: the sky light under water. Without droplets s_sun = 1,
// E_c = ΔE_sky = 0: that is I_naug.
//
// Water: exact unpolarised Fresnel with deterministic splitting into the
// reflected and refracted branches, total internal reflection, radiance ×
// (η_t/η_i)² across the surface, depth cap and Russian roulette; overlapping
// droplets are one body of water (union).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/mesh.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// The unoccluded sky's irradiance: the solve's model C_p·L_env (I_naug then
/// reproduces the photo) or the panorama's SH (+ its bright lights when split).
enum class RenderSky { Solve, Sh };

/// The parameters of DropletRender, named as on the command line
/// (dropletrender_params() binds them; their meaning is in the README).
struct DropletRenderSettings {
    int spp = 16; ///< camera samples per pixel (stratified; rounded up to sx·sy)
    float adaptive = 0.15f; ///< first-pass agreement tolerance (relative); 0: every pixel takes spp
    unsigned seed = 0; ///< random stream
    int depth = 12; ///< interactions per path
    float cutoff = 1e-2f; ///< under this throughput a branch goes on by Russian roulette
    float ior = 1.333f; ///< water
    bool dispersion = false; ///< per-channel IOR (R 1.3315, G 1.3354, B 1.3396)
    float sun_diameter = 0.53f; ///< angular diameter, degrees (soft shadows, glints)
    bool caustics = true; ///< light through the water onto the proxy (0: blocked)
    float photons
        = 12; ///< photons per pixel² of each droplet's sun cross-section at 16 spp (× spp/16)
    float caustic_radius = 0.8f; ///< Gaussian σ of the caustic density estimate, pixels
    RenderSky sky = RenderSky::Solve;
    bool specular = false; ///< add the solve's k·(n·h)^α term (its albedo texture holds it already)
    bool shadows = true; ///< sun visibility through the droplets
    bool env_occlusion = true; ///< the sky light near and under droplets (0: unoccluded everywhere)
    int env_rays = 4; ///< cone rays per pixel and nearby droplet at 16 spp (× spp/16)
    int water_rays = 8; ///< sky-under-water paths per map node at 16 spp (× spp/16)
    int env_step = 2; ///< sky-light change on a grid every env_step pixels (1: every pixel)
    bool sun_glints = true; ///< escaping rays see the sun disc
    bool env_filter = true; ///< the panorama and sun disc averaged over a ray's footprint
    bool backplate = true; ///< camera paths leaving the droplets into the frame see the photo
    bool trace_all = false; ///< trace every pixel instead of the footprint (checks)
    float margin = 1.0f; ///< sky-light footprint: droplet screen box grown by this × its size
    std::optional<Imath::V3f> esun; ///< override dfx:Esun (R, G, B)
    std::optional<Imath::V3f> sundir; ///< override dfx:sundir (towards the sun, the scene's world)
    /// Turn the panorama about +Y, degrees (dfx/latlong.h convention: + turns
    /// what was seen towards +Z towards +X); added to the scene pose's yaw.
    float env_yaw = 0;
    std::string passes; ///< write the compositor passes to this EXR (the operator does)
    std::string tile; ///< "i/n": render band i of n and output only it (the operator crops)
    // Depth of field (README "Depth of field"): a thin lens of radius `aperture`
    // focused at `focus`, or from fstop and the focal length, or the proxy's
    // dfx:lens_aperture / dfx:focus_distance (DofEstimate), or EXIF FNumber.
    bool dof = true; ///< use a lens when one is given or known; 0: pinhole
    std::optional<float> focus; ///< focus distance along the view axis, metres
    std::optional<float> aperture; ///< lens radius, metres
    std::optional<float> fstop; ///< f-number (with focal_length or EXIF FocalLength)
    std::optional<float> focal_length; ///< real focal length, mm (default: EXIF, else from hfov)
    // Not parameters:
    /// Build DropletRenderResult::passes (15 float channels per pixel: about
    /// 120 MB at 1080p). The operator sets it when `passes=` is given.
    bool make_passes = false;
    int max_photons = 2000000; ///< photons per droplet at most, at 16 spp (× spp/16)
    ProgressFn progress; ///< fraction in [0, 1]
};
const ParamTable<DropletRenderSettings>& dropletrender_params();

/// Depth of field: the traced footprint grows by at most this many pixels
/// (circles of confusion beyond it are cut, with a warning).
constexpr int k_dof_max_coc_pixels = 64;

struct DropletRenderStats {
    size_t traced_pixels = 0;
    size_t camera_region_pixels = 0; ///< where camera rays may meet a droplet
    size_t shadow_region_pixels = 0; ///< where shadow rays are cast
    double traced_fraction = 0;
    size_t droplets = 0, droplet_triangles = 0, proxy_triangles = 0;
    size_t photons_emitted = 0;
    double photon_power_entering[3]
        = { 0, 0, 0 }; ///< sun power that hit a droplet first (W-ish units)
    double photon_power_deposited[3] = { 0, 0, 0 }; ///< reached the proxy
    double sun_trapped_fraction[3]
        = { 0, 0, 0 }; ///< sun light the water traps on the leaf under droplets / its first arrival
    double photon_power_escaped[3] = { 0, 0, 0 }; ///< left to the environment
    double photon_power_lost[3] = { 0, 0, 0 }; ///< depth cap
    double caustic_power_in_grid[3]
        = { 0, 0, 0 }; ///< Σ E_c·area over the image (after the estimate)
    double naug_mean_relative_error = 0; ///< |I_naug − photo| / photo on proxy pixels
    size_t camera_rays = 0; ///< rays cast for camera samples
    size_t total_rays = 0; ///< every Embree query (camera, paths, shadow, sky, photons)
    size_t bad_env_texels = 0;
    double setup_seconds = 0, photon_seconds = 0, camera_seconds = 0;
    double sky_grid_seconds = 0; ///< part of camera_seconds: ΔE_env grid nodes
    size_t photon_rays = 0, sky_grid_rays = 0; ///< Embree queries of those phases
    size_t wet_pixels = 0; ///< sky-under-water map nodes (every 2nd pixel) under water
    double water_seconds = 0; ///< the sky-under-water map
    size_t water_rays_cast = 0; ///< its Embree queries
    double lens_aperture = 0, lens_focus = 0; ///< the lens used (0: pinhole), metres
    double max_coc_pixels = 0; ///< largest circle of confusion traced, pixels
    size_t water_fallbacks = 0; ///< leaf points under water off the map (traced on the spot)
    int water_rays = 0; ///< sky-under-water paths per wet pixel (after spp scaling)
};

/// Everything the renderer produces. I_aug / I_naug have the photo's channels
/// (first three rendered, any further ones copied); M has one channel "A";
/// `passes` is the compositor's layer set (see README "Passes"). Errors,
/// warnings and figures ride on the Result.
struct DropletRenderResult : Result {
    OIIO::ImageBuf I_aug, I_naug, M, passes;
    DropletRenderStats stats;
    bool identity = false; ///< no droplets: the outputs are the photo itself
};

/// Working form. `photo` scene-linear colour, `proxy` PROXY layout, `solve`
/// SOLVE layout (albedo.*, specular.k, dfx:Esun, dfx:sundir), `env` the
/// rescaled lat-long panorama (dfx:sh9 or SHRescale's split used when
/// present), `drops` closed outward meshes in world metres. With `roi`
/// defined, only its pixels are rendered — each bit-identical to the same
/// pixel of a full render (photons, the water map and the sky-light grid are
/// those of the whole image); outside it I_aug = I_naug and M = 0. False with
/// the error on `out` naming the input and the cause. Never produces NaN.
bool droplet_render(DropletRenderResult& out, const OIIO::ImageBuf& photo,
    const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& solve, const OIIO::ImageBuf& env,
    const MeshList& drops, const DropletRenderSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);
/// Returning form.
DropletRenderResult droplet_render(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const OIIO::ImageBuf& solve, const OIIO::ImageBuf& env, const MeshList& drops,
    const DropletRenderSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class DropletRenderOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
