// SPDX-License-Identifier: Apache-2.0
// StrokeToHeightfield (paper §5.2, docs/design.md §8.1): white droplet strokes →
// height field of resting droplets, plus a connected-component label image.
//
//   mask  = stroke value > threshold        (mean of the first ≤ 3 channels)
//   d     = exact EDT of the mask (px; the image border counts as background)
//   per 8-connected component c:  g = d / d_max(c),  H = aspect · d_max(c)
//   h     = H · g^(1/n)   (profile=root, default; "the larger n, the flatter")
//         = H · g^n       (profile=literal, the paper's words taken literally)
//   h     = (Gaussian_σ * h) ⊙ mask          (Hadamard product removes leakage)
//
// Output: the HEIGHTFIELD layout (dfx/layouts.h), 2 float channels
// `height,label`; height in pixels (metadata dfx:height_units = "pixels"),
// label = component id (0 = background).
#pragma once

#include <string>

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// h = H·g^(1/n) (Root: flatter with larger n) or H·g^n (Literal).
enum class HeightProfile { Root, Literal };

/// The parameters of StrokeToHeightfield (heightfield_params() binds them).
struct HeightfieldSettings {
    float n = 4.0f; ///< profile exponent
    HeightProfile profile = HeightProfile::Root;
    float aspect = 0.6f; ///< peak height / d_max of each droplet
    float sigma = 1.0f; ///< Gaussian σ in pixels (0 = none)
    float threshold = 0.5f; ///< stroke value above which a pixel is droplet
    int min_area = 3; ///< smaller components are removed (with a warning)
    double max_area = 4.0e6; ///< larger components are an error (pixels)
    ProgressFn progress; ///< not a parameter: fraction in [0, 1]
};
const ParamTable<HeightfieldSettings>& heightfield_params();

/// What happened, for the warnings and for tests.
struct HeightfieldReport {
    int droplets = 0; ///< components kept
    int removed_small = 0; ///< components under min_area, removed
    int touching_border = 0; ///< kept components that touch the image border
    long long non_binary = 0; ///< pixels strictly between 0 and 1 (thresholded)
    long long largest_area = 0; ///< pixels of the largest component
    double largest_d_max = 0; ///< largest d_max (px)
};

struct HeightfieldResult : Result {
    OIIO::ImageBuf heightfield; ///< HEIGHTFIELD layout
    HeightfieldReport report;
};

/// Largest stroke image accepted (pixels); memory is about 30 bytes per pixel.
constexpr double k_heightfield_max_pixels = 64.0e6;

/// Working form: the height field of the strokes inside `roi` (default: all
/// of them; outside it counts as background), with the report and its
/// warnings. False with an error on `out` for an empty image, an image above
/// k_heightfield_max_pixels or a component above settings.max_area.
bool stroke_to_heightfield(HeightfieldResult& out, const OIIO::ImageBuf& strokes,
    const HeightfieldSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
HeightfieldResult stroke_to_heightfield(const OIIO::ImageBuf& strokes,
    const HeightfieldSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class StrokeToHeightfieldOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
