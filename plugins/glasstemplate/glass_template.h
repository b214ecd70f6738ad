// SPDX-License-Identifier: Apache-2.0
// GlassTemplate (paper §7, Fig. 14; DESIGN.md §3 "GlassTemplate"): a picture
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

#include <dfx/operator.h>

#include "droplet_pattern.h"
#include "stroke_to_heightfield.h"
#include "pane_render.h"

namespace dfx {

struct GlassTemplateSettings {
    float black_below = 0.25f; ///< template value < this → black (fog)
    float white_above = 0.75f; ///< template value > this → white (clear)
    float grey_min_width = 3.0f; ///< thinner grey slivers (antialiased edges) are reassigned
    glass::DropletPatternSettings droplets;
    size_t max_droplets = 20000;
    HeightfieldOptions heightfield { 0.5f, 4.0f, false, 0.5f, 1.0f, 3 }; ///< StrokeToHeightfield
    glass::FogSettings fog;
    float fog_blur = 41.0f; ///< Gaussian width (oiiotool --blur W) where G = 1, pixels
    float fog_veil = 0.3f; ///< scattered room light mixed in where G = 1
    Imath::V3f fog_color { 0.22f, 0.23f, 0.25f };
    double hfov_degrees = 0; ///< 0: EXIF of the background, else a 50 mm lens
    glass::PaneScene scene; ///< focal_pixels is set from hfov
    uint64_t seed = 1; ///< drives droplets, dots and sub-pixel jitter
};

/// What a run produced besides the images (for messages and tests).
struct GlassTemplateReport {
    size_t grey_pixels = 0, black_pixels = 0, white_pixels = 0;
    double droplets_wanted = 0;
    size_t droplets_placed = 0;
    size_t droplets_rendered = 0;  ///< height-field components (merged or too small ones gone)
    size_t thin_grey_removed = 0; ///< grey pixels reassigned by grey_min_width
    bool template_resampled = false;
    bool identity = false; ///< all white: the background was returned unchanged
    std::vector<std::string> warnings;
    /// Wall-clock seconds of the stages: pattern, height field, fog, render.
    double seconds_pattern = 0, seconds_heightfield = 0, seconds_fog = 0, seconds_render = 0;
    /// Process CPU seconds (all threads) of the same stages.
    double cpu_seconds_pattern = 0, cpu_seconds_heightfield = 0, cpu_seconds_fog = 0,
           cpu_seconds_render = 0;
};

/// Working form. `background` is scene-linear float; `templ` data float (any
/// size: resampled to the background with a warning). Writes `final_image`
/// (background's channels) and `passes` (droplet.A, gloss.Y, fog.dots,
/// height, region). Returns false with `error` set on bad input.
bool glass_template(OIIO::ImageBuf& final_image, OIIO::ImageBuf& passes,
    const OIIO::ImageBuf& templ, const OIIO::ImageBuf& background,
    const GlassTemplateSettings& settings, GlassTemplateReport& report, std::string& error,
    const std::function<void(double)>& progress = {}, int nthreads = 0);

/// The registry entry (what the plugin exports).
class GlassTemplateOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
    /// The declared defaults as settings (what `--glasstemplate` alone uses).
    /// GlassTemplateSettings{} holds the same values; a test keeps them equal.
    static GlassTemplateSettings default_settings();
    /// Settings from parsed parameters (shared by run() and tests).
    static bool settings_from_params(
        const Params& params, GlassTemplateSettings& settings, std::string& error);
};

} // namespace dfx
