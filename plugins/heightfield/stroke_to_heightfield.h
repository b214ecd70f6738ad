// SPDX-License-Identifier: Apache-2.0
// StrokeToHeightfield (paper §5.2, DESIGN.md §3): white droplet strokes →
// height field of resting droplets, plus a connected-component label image.
//
//   mask  = stroke value > threshold        (mean of the first ≤ 3 channels)
//   d     = exact EDT of the mask (px; the image border counts as background)
//   per 8-connected component c:  g = d / d_max(c),  H = aspect · d_max(c)
//   h     = H · g^(1/n)   (profile=root, default; "the larger n, the flatter")
//         = H · g^n       (profile=literal, the paper's words taken literally)
//   h     = (Gaussian_σ * h) ⊙ mask          (Hadamard product removes leakage)
//
// Output: 2 float channels `height,label`; height in pixels (metadata
// dfx:height_units = "pixels"), label = component id (0 = background).
#pragma once

#include <string>

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>

namespace dfx {

struct HeightfieldOptions {
    float threshold = 0.5f; ///< stroke value above which a pixel is droplet
    float n = 4.0f; ///< profile exponent
    bool literal = false; ///< h = H·g^n instead of H·g^(1/n)
    float aspect = 0.6f; ///< peak height / d_max of each droplet
    float sigma = 1.0f; ///< Gaussian σ in pixels (0 = none)
    int min_area = 3; ///< smaller components are removed (with a warning)
    double max_area = 4.0e6; ///< larger components are an error (pixels)
    ProgressFn progress; ///< optional, fraction in [0, 1]
};

/// What happened, for the operator's warnings and for tests.
struct HeightfieldReport {
    int droplets = 0; ///< components kept
    int removed_small = 0; ///< components under min_area, removed
    int touching_border = 0; ///< kept components that touch the image border
    long long non_binary = 0; ///< pixels strictly between 0 and 1 (thresholded)
    long long largest_area = 0; ///< pixels of the largest component
    double largest_d_max = 0; ///< largest d_max (px)
};

/// Largest stroke image accepted (pixels); memory is about 30 bytes per pixel.
constexpr double k_heightfield_max_pixels = 64.0e6;

/// Working form: `dst` gets the height field (`height,label`). Returns false
/// with an error on dst for an empty image, an image above
/// k_heightfield_max_pixels or a component above options.max_area.
bool stroke_to_heightfield(OIIO::ImageBuf& dst, const OIIO::ImageBuf& strokes,
    const HeightfieldOptions& options, HeightfieldReport* report = nullptr, int nthreads = 0);
/// Returning form.
OIIO::ImageBuf stroke_to_heightfield(const OIIO::ImageBuf& strokes,
    const HeightfieldOptions& options, HeightfieldReport* report = nullptr, int nthreads = 0);

class StrokeToHeightfieldOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
