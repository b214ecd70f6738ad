// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve (paper §4.3–4.4, Algorithm 1; docs/design.md §6).
//
// Shading model (paper eq. 1 in docs/design.md §1 units), per stroke pixel p, channel c:
//   I_pc = (a_pc/π)·(E_c·max(n_p·l, 0)·s_p + C_p·L_c) + k_p·max(n_p·h_p, 0)^α·s_p·S_c
// with S = E_sun in the physical frame. Only a·E, a·L and E/L are identifiable per
// channel (step 3), and the per-channel gauge rescales E but not the pixels' specular
// highlight. Default (the paper): S = E in the gauge's frame, exact when the scene
// satisfies the gauge. specular_colour=free: S is solved with E and L (three more
// non-negative unknowns in the initialisation; its scale shared with k is fixed by
// lum(S) = lum(E)), exact in any gauge on eq. 1 data.
// a ∈ [0,1] albedo, k ∈ [0,1] specular, s_p ∈ {0,1} the stroke's sun visibility
// (shadow labels), C_p = π (hemisphere) or π(1 + n·up)/2 (skydome), h_p the half
// vector between l and the direction to the camera (the camera is at the origin).
//
//  1. Initialisation (§4.3, eq. 2): diffuse only, one albedo per material, the
//     lights by the colour-order-constrained 6-variable least squares (light_lsq.h),
//     alternated with the closed-form per-material albedo.
//  2. Algorithm 1: eq. 3 (per-pixel a, k; box-constrained sparse QP by FISTA,
//     material_qp.h) then eq. 4 (E, L; light_lsq.h), until |ΔE|² + |ΔL|² ≤ T or the cap.
//  3. Gauge (only a·E, a·L and E/L are identifiable per channel): after every light
//     update, rescale each channel so that the total irradiance E_c·max(n̄·l,0) + C(n̄)·L_c
//     on the mean stroke normal n̄ is neutral and the mean stroke albedo luminance is
//     `mean_albedo`; or so that the mean albedo of one stroke label is `known_albedo`.
//  4. Albedo texture for every proxy pixel: a = π·I / (E·max(n·l,0) + C·L), clamped
//     (s = 1: a Lambertian re-render of the proxy with its own shadows reproduces the photo).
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
#include <dfx/shading.h>

namespace dfx {

enum class GaugeMode { MeanAlbedo, Region };
enum class SunMode { Auto, Fixed };
enum class SpecularColour { Sun, Free };
enum class Interreflection { Auto, On, Off };
enum class SkyColour { Order, Surroundings, Given };

/// The parameters of MaterialStrokeSolve (stroke_solve_params() binds them),
/// named as on the command line (C_p's model is `Cmodel`, as in the paper).
struct StrokeSolveSettings {
    /// Unset: a given direction (sundir, or sun_azimuth + sun_elevation), else
    /// the proxy's dfx:sundir, else auto. Auto: estimate it, and refuse a
    /// given direction; Fixed: require one.
    std::optional<SunMode> sun;
    std::optional<Imath::V3d> sundir; ///< world, towards the sun (any length)
    std::optional<double> sun_azimuth; ///< degrees from −Z towards +X; with sun_elevation
    std::optional<double> sun_elevation; ///< degrees above the horizon; with sun_azimuth
    double alpha = 1.0; ///< specular exponent
    double gamma1 = 5.0, gamma2 = 3.0, gamma3 = 5.0; ///< eq. 3 weights
    double s = 10.0, c = 0.15; ///< m_p = 1 − 1/(1 + e^{−s(|∇I|² − c)})
    double threshold = 1e-6; ///< T on |ΔE|² + |ΔL|² (light units squared)
    int max_iterations = 30; ///< cap of Algorithm 1
    /// C_p: visibility (π·V_p from rays against the proxy), hemisphere (π) or skydome.
    SkyModel Cmodel = SkyModel::Visibility;
    /// The irradiance R_p the other proxy surfaces send (docs/design.md §6.6). Auto: on
    /// when some ray from the proxy meets the proxy (more than one convex surface).
    Interreflection interreflection = Interreflection::Auto;
    int visibility_rays = 64; ///< cosine-weighted rays per stroke pixel (V_p, R_p)
    int texture_rays = 16; ///< rays per other proxy pixel (the texture's V and R)
    bool specular = true; ///< false: no specular term (k = 0)
    int bootstrap = 64; ///< resamples of stroke blocks for the uncertainties (0: none)
    int bootstrap_block = 16; ///< block size in pixels of the bootstrap
    /// Sun (default, the paper): the highlight has the sun's colour, S = E_sun,
    /// in the gauge's frame. Free: S is solved with the lights (exact in any
    /// gauge on synthetic eq. 1 data; on real photos it can over-fit).
    SpecularColour specular_colour = SpecularColour::Sun;
    /// The sky's colour. Order (the paper): the sky is bluer than the sun,
    /// L_R <= L_G <= L_B, its colour solved. Surroundings: the colour of the light the
    /// photo's own surroundings send the strokes (PhotoEnv's panorama of the photo and
    /// proxy, its SH irradiance on each stroke normal weighted by its open sky), only
    /// its brightness solved. Given: sky_colour. Both fix the sky's colour, and with it
    /// the white balance: the gauge keeps only the mean albedo's luminance.
    SkyColour sky = SkyColour::Order;
    std::array<double, 3> sky_colour { 1, 1, 1 }; ///< sky=colour: the sky's r,g,b (any scale)
    int sky_surroundings_width = 256; ///< sky=surroundings: the panorama's width (not a parameter)
    GaugeMode gauge = GaugeMode::MeanAlbedo;
    double mean_albedo = 0.25; ///< gauge: mean stroke albedo (luminance)
    int gauge_label = 1; ///< gauge=region: the material label of known albedo
    std::array<double, 3> known_albedo { 0.5, 0.5, 0.5 };
    double sun_fraction = 0.6; ///< prior when sun and sky cannot be separated
    double min_separability = 1e-3; ///< sin² of the angle between the sun and sky columns
    // Not parameters:
    int fista_max_iterations = 300;
    double fista_tolerance = 1e-5; ///< max |Δx| of an eq. 3 sweep that stops it
    ProgressFn progress;
};
const ParamTable<StrokeSolveSettings>& stroke_solve_params();

/// Everything the solve found: the SOLVE image, the lights and the figures
/// (the operator hands the warnings and infos to the host).
struct StrokeSolveResult : Result {
    OIIO::ImageBuf solve; ///< SOLVE layout (dfx/layouts.h) with its metadata
    std::array<double, 3> E_sun {}, L_env {};
    std::array<double, 3> S_spec {}; ///< specular colour S (lum(S) = lum(E_sun))
    std::array<double, 3> E_init {}, L_init {}; ///< after the initialisation
    Imath::V3d sundir { 0, 1, 0 };
    double sun_uncertainty_degrees = 0; ///< sun=auto: 95 % radius; 0 when given
    double sun_uncertainty_curvature = 0; ///< the part from the residual's curvature
    double sun_uncertainty_bootstrap = 0; ///< the part from the bootstrap over stroke blocks
    /// 95 % intervals per channel (bootstrap over stroke blocks, see the README).
    std::array<double, 3> E_low {}, E_high {}, L_low {}, L_high {};
    bool interreflection_used = false;
    /// sky=surroundings or colour: the sky's colour used, luminance 1 (L_env = μ·it);
    /// {0, 0, 0} with sky=order.
    std::array<double, 3> sky_colour {};
    long proxy_ray_hits = 0; ///< rays from stroke pixels that met the proxy
    std::vector<float> visibility; ///< V_p per stroke pixel (order below)
    std::vector<std::array<float, 3>> bounce; ///< R_p per stroke pixel
    bool sun_estimated = false;
    int iterations = 0;
    bool converged = false; ///< stopped by T (false: the cap)
    double last_change = 0; ///< |ΔE|² + |ΔL|² of the last iteration
    double residual_rms = 0; ///< RMS of model − photo over stroke pixels, channels
    /// Algorithm 1's objective J (data + albedo and specular smoothness, eq. 3 without
    /// the proximal term) after each eq. 3 and each eq. 4 step: 2 values per
    /// iteration. Block-coordinate descent over a fixed feasible set: non-increasing.
    std::vector<double> objective;
    bool separable = true;
    double separability = 0;
    bool order_active = false;
    /// The colour-order test when a bound binds: what the bounds add to the residual sum
    /// of squares in residual variances, and κ, the block (cluster-robust) variance of
    /// the bounds' effect over the independent-residual one (the test divides by
    /// max(1, κ); κ = 1 for the initialisation's own fit and when no bound binds).
    double order_excess_variances = 0;
    double order_variance_factor = 1.0;
    std::string order_active_which;
    // Per stroke pixel used by the solve (same order everywhere).
    std::vector<int> pixel_x, pixel_y, material;
    std::vector<std::array<float, 3>> albedo;
    std::vector<float> specular;
};

/// Working form: out.solve becomes the SOLVE image (albedo.R/G/B, specular.k,
/// stroke.mask, stroke_albedo.R/G/B) with its metadata. Errors on `out` for bad
/// input. A ROI is not supported (the lights are fitted to every stroke pixel).
bool stroke_solve(StrokeSolveResult& out, const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const OIIO::ImageBuf& strokes, const StrokeSolveSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);
/// Returning form.
StrokeSolveResult stroke_solve(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const OIIO::ImageBuf& strokes, const StrokeSolveSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);

/// The sun the settings ask for: a direction, or "estimate it".
struct SunChoice {
    bool automatic = false;
    Imath::V3d direction { 0, 1, 0 };
};
/// Step 0 of the solve, exposed for tests: explicit sundir > explicit
/// azimuth/elevation > explicit sun=auto > the proxy's dfx:sundir > auto.
/// False (error on `out`) for conflicting or incomplete settings.
bool resolve_sun(StrokeSolveResult& out, const StrokeSolveSettings& settings,
    const OIIO::ImageSpec& proxy, SunChoice& sun);

/// Decode the stroke label of a first-channel value (README: label = round(v·255)).
/// material 0 = no stroke; shadow = true for labels 129..255.
void decode_stroke_label(float value, int& material, bool& shadow);

/// Sun direction from azimuth/elevation in degrees: elevation above the horizon
/// (+Y up), azimuth in the horizontal plane from −Z (the camera's forward at zero
/// pitch) towards +X.
Imath::V3d sun_direction_from_angles(double azimuth_degrees, double elevation_degrees);

class MaterialStrokeSolveOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
