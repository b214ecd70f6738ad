// SPDX-License-Identifier: Apache-2.0
// GlassTemplate (paper §7, Fig. 14; docs/design.md §10): a picture
// made of droplets on a window pane, from a hand-drawn template with black,
// grey and white regions, over a background seen through the glass.
//
//   grey  (T_g): random droplet strokes P_g (Poisson-disc), T_g ⊙ P_g →
//                StrokeToHeightfield → water droplets refracting the background
//                (pane_render.h);
//   black (T_b): random tiny dots → gloss map G (their local density) → a
//                fogged-glass blur of the background, strength ∝ G, made by
//                blending OIIO Gaussian blurs of widths w·k/4, k = 0…4;
//   white (T_w): clear glass, the background unchanged.
//
// Stack order: template (data), background (colour) → pushes the final image
// (colour), then the passes (data): droplet.A, gloss.Y, fog.dots, height, region.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/constants.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

#include "droplet_pattern.h"
#include "stroke_to_heightfield.h"
#include "pane_render.h"

namespace dfx {

/// The parameters of GlassTemplate (glass_template_params() binds them),
/// named as on the command line. The kernel hands them on to its building
/// blocks (droplet_pattern.h, StrokeToHeightfield, pane_render.h).
struct GlassTemplateSettings {
    float black_below = 0.25f; ///< template value < this → black (fog)
    float white_above = 0.75f; ///< template value > this → white (clear)
    float grey_min_width = 3.0f; ///< thinner grey slivers (antialiased edges) are reassigned
    float density = 0.45f; ///< grey: fraction covered by droplet strokes
    Imath::V2f radius { 2.0f, 14.0f }; ///< grey: droplet radius range min, max (pixels)
    float elongation = 0.2f; ///< grey: ellipse stretch e
    float gap = 1.5f; ///< grey: clear distance kept between strokes, pixels
    size_t max_droplets = 20000; ///< refuse densities that need more droplets
    float aspect = 0.5f; ///< droplet peak height / d_max (StrokeToHeightfield)
    float exponent = 4.0f; ///< n of the profile g^(1/n) (StrokeToHeightfield)
    float smooth = 1.0f; ///< Gaussian σ of the height field, pixels (StrokeToHeightfield)
    float fog_density = 0.35f; ///< black: fraction covered by tiny dots
    float dot_size = 0.7f; ///< black: dot radius, pixels
    float gloss_window = 9.0f; ///< black: Gaussian width measuring the dot density, pixels
    float fog_blur = 41.0f; ///< Gaussian width (oiiotool --blur W) where G = 1, pixels
    float fog_veil = 0.3f; ///< scattered room light mixed in where G = 1
    Imath::V3f fog_color { 0.22f, 0.23f, 0.25f };
    double hfov = 0; ///< degrees; 0: dfx:hfov, EXIF, else a 50 mm lens
    double glass_distance = 0.6; ///< camera to glass, metres
    double background_distance = 4.0; ///< glass to background plane, metres
    double ior = k_ior_water;
    Imath::V3d key_dir { -0.45, 0.55, 1.0 }; ///< towards the key light, camera space
    Imath::V3f key_color { 6.0f, 5.8f, 5.5f }; ///< key light radiance
    double key_size = 4.0; ///< key light angular radius, degrees
    Imath::V3d fill_dir { 0.6, -0.25, 1.0 }; ///< towards the fill light
    Imath::V3f fill_color { 0.0f, 0.0f, 0.0f }; ///< fill light radiance (0 = off)
    double fill_size = 10.0; ///< fill light angular radius, degrees
    Imath::V3f room { 0.02f, 0.02f, 0.025f }; ///< uniform room radiance
    std::string env; ///< lat-long panorama file for the room (the operator reads it)
    double env_scale = 1.0;
    double env_yaw = 0.0; ///< degrees about +Y
    int samples = 3; ///< sub-pixel samples per axis on droplet pixels
    uint64_t seed = 1; ///< drives droplets, dots and sub-pixel jitter
    // Not parameters:
    const OIIO::ImageBuf* environment = nullptr; ///< the panorama `env` names, scene-linear
    ProgressFn progress;
};
const ParamTable<GlassTemplateSettings>& glass_template_params();

/// What a run produced besides the images (for messages and tests).
struct GlassTemplateReport {
    size_t grey_pixels = 0, black_pixels = 0, white_pixels = 0;
    double droplets_wanted = 0;
    size_t droplets_placed = 0;
    size_t droplets_rendered = 0; ///< height-field components (merged or too small ones gone)
    size_t thin_grey_removed = 0; ///< grey pixels reassigned by grey_min_width
    bool template_resampled = false;
    bool identity = false; ///< all white: the background was returned unchanged
    /// Wall-clock seconds of the stages: pattern, height field, fog, render.
    double seconds_pattern = 0, seconds_heightfield = 0, seconds_fog = 0, seconds_render = 0;
    /// Process CPU seconds (all threads) of the same stages.
    double cpu_seconds_pattern = 0, cpu_seconds_heightfield = 0, cpu_seconds_fog = 0,
           cpu_seconds_render = 0;
};

struct GlassTemplateResult : Result {
    OIIO::ImageBuf final_image; ///< background's channels
    OIIO::ImageBuf passes; ///< GLASS PASSES layout (dfx/layouts.h)
    GlassTemplateReport report;
};

/// Working form. `background` is scene-linear float; `templ` data float (any
/// size: resampled to the background with a warning). Errors on `out` for bad
/// input. A ROI is not supported (the droplet pattern covers the whole pane).
bool glass_template(GlassTemplateResult& out, const OIIO::ImageBuf& templ,
    const OIIO::ImageBuf& background, const GlassTemplateSettings& settings = {},
    OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
GlassTemplateResult glass_template(const OIIO::ImageBuf& templ, const OIIO::ImageBuf& background,
    const GlassTemplateSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

/// The registry entry (what the plugin exports).
class GlassTemplateOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
