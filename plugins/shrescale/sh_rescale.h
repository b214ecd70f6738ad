// SPDX-License-Identifier: Apache-2.0
// SHRescale (paper §4.5): rescale a new HDR panorama so that its irradiance on
// the stroke pixels matches the sky light recovered from the photo.
//
//   1. Project the lat-long panorama on the 9 real SH basis functions (l ≤ 2),
//      with the exact solid angle of each texel row (latlong.h):
//        L_k = Σ_texels L(ω) Y_k(ω) ΔΩ_row
//   2. Irradiance by Ramamoorthi & Hanrahan's closed form (their eq. 13):
//        E'(n) = c1 L22 (x²−y²) + c3 L20 z² + c4 L00 − c5 L20
//              + 2c1 (L2−2 xy + L21 xz + L2−1 yz) + 2c2 (L11 x + L1−1 y + L10 z)
//      clamped at 0 (an order-2 fit of a high-contrast map can ring negative).
//   3. Per channel, closed-form least squares over the stroke pixels p ∈ Φ:
//        μ = argmin Σ (μ E'(n_p) − C_p L_env)² = Σ E'(n_p) C_p L_env / Σ E'(n_p)²
//      with C_p = π (hemisphere) or π(1 + n_p·up)/2 (skydome), docs/design.md §1.
//   4. Output: the (optionally yaw-rotated) panorama × μ, with dfx:mu and
//      dfx:sh9 (the rescaled map's coefficients, coefficient-major RGB).
//
// Sun + sky split (beyond 9 coefficients, the paper's own decomposition of a
// sun modelled exactly and a sky by low-order SH): texels whose Rec.709
// luminance exceeds k × the map's mean luminance (solid-angle weighted) are
// taken out of the projection and grouped by a fixed grid of cells of about
// `cluster_degrees`; each cell is one directional light j with unit direction
// ω_j (the luminance-weighted mean of its texel centres) and per-channel power
// Φ_j = ω_j · Σ_t L_t ΔΩ_t ω_t (so it is exact for every normal that sees the
// whole cell). Then
//   E'(n) = max(0, E_SH9(residual map; eq. 13)) + Σ_j Φ_j max(0, n·ω_j).
// No texel above the threshold → no light → exactly the 9-coefficient result.
//
// The basis is evaluated on world (x, y, z) directly (+Y up), the storage order
// is [L00, L1−1, L10, L11, L2−2, L2−1, L20, L21, L22] (prefilter.c, Blender).
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>
#include <dfx/sh9.h>
#include <dfx/shading.h>

namespace dfx {

/// A directional light of the sun + sky split: irradiance power·max(0, n·dir).
struct DirectionalLight {
    Imath::V3d dir; ///< unit, world, towards the light
    Imath::V3d power; ///< per channel, Σ L·ΔΩ projected on dir (irradiance at normal incidence)
    long texels = 0; ///< texels merged into this light
};

/// Which texels become directional lights (see the header comment).
/// Default-constructed: no extraction (threshold 0), as the pure-SH9 callers
/// expect; the operator's defaults (lights=1) are threshold 5, 6°, 256.
struct LightExtraction {
    /// k: a texel is bright when its luminance > k × mean luminance; ≤ 0: no extraction
    double threshold = 0;
    /// grid cell size (degrees): the bright texels of a cell merge; 0: one light per texel
    double cluster_degrees = 6;
    /// at most this many cells (the most powerful); the others' texels stay in the SH part
    int max_lights = 256;
};

struct ShProjection {
    ShProjection()
    {
        coeffs.fill(Imath::V3d(0.0)); // Imath vectors do not zero themselves
        residual.fill(Imath::V3d(0.0));
    }
    Sh9 coeffs; ///< every texel except the excluded sun disc (the pure-SH9 projection)
    Sh9 residual; ///< coeffs without the extracted light texels (= coeffs when none)
    std::vector<DirectionalLight> lights; ///< the extracted lights (empty: pure SH9)
    long excluded_texels = 0; ///< texels inside the sun disc (when excluded)
    long light_texels = 0; ///< texels taken out of `residual` into `lights`
    long dropped_cells = 0; ///< bright cells left in the SH part because of max_lights
    double mean_luminance = 0; ///< solid-angle mean over the non-excluded texels
    double luminance_threshold = 0; ///< k × mean_luminance (0 when no extraction)
};

/// Project a lat-long panorama (≥ 3 float channels, W = 2H; first 3 used)
/// onto the SH basis. Texels whose direction lies within `exclude_radius`
/// radians of `exclude_dir` are left out (exclude_radius ≤ 0: none): they are
/// neither in the SH nor in the lights. With `extraction.threshold` > 0 the
/// bright texels are split out as directional lights (ShProjection::residual,
/// ::lights). The result is deterministic for any thread count (rows are
/// summed in order).
bool sh_project(const OIIO::ImageBuf& panorama, ShProjection& out, std::string* error,
    const Imath::V3d& exclude_dir = Imath::V3d(0, 1, 0), double exclude_radius = 0,
    int nthreads = 0, const LightExtraction& extraction = LightExtraction());

/// E'(n) of the split model: max(0, E_SH9(residual)) + Σ_j Φ_j max(0, n·ω_j),
/// per channel. With no lights: sh9_irradiance clamped at 0.
Imath::V3d split_irradiance(
    const Sh9& residual, const std::vector<DirectionalLight>& lights, const Imath::V3d& n);

/// Rotate a lat-long panorama about +Y by `yaw_radians` (latlong.h's
/// convention: what was seen at d is seen at R_y(yaw)·d), linear interpolation
/// along rows (exact column shift when yaw is a multiple of 2π/W).
bool rotate_latlong(
    OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, double yaw_radians, int nthreads = 0);

/// Direction of the brightest texel (Rec.709 luminance of the 3×3 box mean).
Imath::V3d brightest_direction(const OIIO::ImageBuf& panorama);

/// Inputs of the fit: the stroke pixels' unit normals and C_p·L_env.
struct RescaleFit {
    Imath::V3d mu;
    double relative_rms = 0; ///< ‖μE' − C L‖ / ‖C L‖ over the strokes (all channels)
    long pixels = 0;
};

/// What μ matches: the sky per channel (the paper; the panorama takes the
/// solved sky's colour), or its Rec.709 luminance only (one μ for the three
/// channels; the panorama keeps its own colour).
enum class MuMode { Channels, Luminance };

/// μ (closed form) with E' = split_irradiance(coeffs, lights, n): per channel
/// μ_c = Σ E'_c·C_p·L_c / Σ E'_c², or with MuMode::Luminance one
/// μ = Σ Y(E')·C_p·Y(L) / Σ Y(E')² for all three (Y = Rec.709 luminance).
/// Fails when a channel (the luminance) has Σ E'² = 0.
bool fit_mu(const Sh9& coeffs, const std::vector<DirectionalLight>& lights,
    const std::vector<Imath::V3d>& normals, const Imath::V3d& l_env, SkyModel model,
    RescaleFit& fit, std::string* error, MuMode mode = MuMode::Channels);

/// μ per channel with the pure 9-coefficient E' (no lights).
bool fit_mu(const Sh9& coeffs, const std::vector<Imath::V3d>& normals, const Imath::V3d& l_env,
    SkyModel model, RescaleFit& fit, std::string* error);

/// Where the panorama's sun is, for exclude_sun.
enum class SunSource { Brightest, Solve };
/// C_p: the solve's dfx:Cmodel (else hemisphere), or a given model.
enum class ShCmodel { Auto, Hemisphere, Skydome };

/// The parameters of SHRescale (sh_rescale_params() binds them).
struct ShRescaleSettings {
    double yaw = 0; ///< degrees about +Y (latlong.h convention)
    bool exclude_sun = false; ///< leave the sun disc out of the fit
    double sun_radius = 3; ///< degrees
    SunSource sun_source = SunSource::Brightest;
    std::optional<Imath::V3d> sundir; ///< explicit sun direction (rotated panorama's frame)
    bool lights = true; ///< the sun + sky split
    double light_threshold = 5; ///< k × mean luminance
    double light_cluster = 6; ///< degrees
    int max_lights = 256;
    ShCmodel cmodel = ShCmodel::Auto;
    std::optional<Imath::V3d> lenv; ///< unset: the solve's dfx:Lenv
    MuMode mu = MuMode::Channels; ///< per channel, or the luminance only
    ProgressFn progress; ///< not a parameter
};
const ParamTable<ShRescaleSettings>& sh_rescale_params();

struct ShRescaleResult : Result {
    OIIO::ImageBuf panorama; ///< the (rotated) panorama × μ, with the dfx: metadata
    ShProjection projection;
    RescaleFit fit;
};

/// Working form: rescale `panorama` (2:1 lat-long, scene-linear) to the sky
/// light L_env of `solve` over its stroke pixels on `proxy` (PROXY and SOLVE
/// layouts). A ROI is not supported (the fit uses the whole panorama).
bool sh_rescale(ShRescaleResult& out, const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& solve,
    const OIIO::ImageBuf& panorama, const ShRescaleSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);
/// Returning form.
ShRescaleResult sh_rescale(const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& solve,
    const OIIO::ImageBuf& panorama, const ShRescaleSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);

/// The registry entry.
class ShRescaleOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
