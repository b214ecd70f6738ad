// SPDX-License-Identifier: Apache-2.0
// TEMPORARY stand-in for StrokeToHeightfield (paper §5.2, DESIGN.md §3), used
// only until plugins/heightfield/ lands; then GlassTemplate calls that
// operator's C++ function so strokes → height field is one piece of code.
//
// binary strokes → exact EDT (border = background) → per 8-connected
// component g = d/d_max → h = aspect·d_max·g^(1/n) → Gaussian (σ) → ⊙ strokes.
#pragma once

#include <OpenImageIO/imagebuf.h>

namespace dfx {
namespace glass {

struct HeightfieldParams {
    float aspect = 0.5f;    ///< peak height / d_max
    float exponent = 4.0f;  ///< n in g^(1/n)
    float sigma = 1.0f;     ///< Gaussian σ in pixels (0 = none)
};

/// `dst`: channels height (pixels), label (component id, 0 = background).
bool standin_stroke_to_heightfield(OIIO::ImageBuf& dst, const OIIO::ImageBuf& strokes,
                                   const HeightfieldParams& params, int nthreads = 0);

}  // namespace glass
}  // namespace dfx
