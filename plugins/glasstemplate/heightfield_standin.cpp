// SPDX-License-Identifier: Apache-2.0
// TEMPORARY: see heightfield_standin.h. Uses the project's EDT (dfx/edt.h).
#include "heightfield_standin.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>

#include <dfx/edt.h>

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace dfx {
namespace glass {

bool
standin_stroke_to_heightfield(ImageBuf& dst, const ImageBuf& strokes, const HeightfieldParams& params,
                              int nthreads)
{
    namespace IBA = OIIO::ImageBufAlgo;
    const int w = strokes.spec().width, h = strokes.spec().height;
    std::vector<float> s(size_t(w) * h);
    strokes.get_pixels(OIIO::ROI(0, w, 0, h, 0, 1, 0, 1), OIIO::TypeFloat, s.data());
    std::vector<uint8_t> mask(s.size());
    for (size_t p = 0; p < s.size(); ++p)
        mask[p] = s[p] > 0.5f;
    std::vector<double> d2;
    squared_distance_transform(mask.data(), w, h, d2, nthreads);
    std::vector<int32_t> labels;
    const int count = label_components(mask.data(), w, h, labels);
    std::vector<double> d_max(size_t(count) + 1, 0.0);
    for (size_t p = 0; p < d2.size(); ++p)
        d_max[labels[p]] = std::max(d_max[labels[p]], std::sqrt(d2[p]));
    ImageBuf height(ImageSpec(w, h, 1, OIIO::TypeFloat));
    float* hp = static_cast<float*>(height.localpixels());
    for (size_t p = 0; p < d2.size(); ++p) {
        const int l = labels[p];
        if (l == 0) {
            hp[p] = 0.0f;
            continue;
        }
        const double g = std::sqrt(d2[p]) / d_max[l];
        hp[p] = float(params.aspect * d_max[l] * std::pow(g, 1.0 / params.exponent));
    }
    if (params.sigma > 0) {
        const float width = 4.0f * params.sigma;  // OIIO gaussian kernel: σ = width / 4
        ImageBuf kx = IBA::make_kernel("gaussian", width, 1.0f);
        ImageBuf ky = IBA::make_kernel("gaussian", 1.0f, width);
        ImageBuf tmp = IBA::convolve(height, kx, true, {}, nthreads);
        height = IBA::convolve(tmp, ky, true, {}, nthreads);
    }
    ImageSpec spec(w, h, 2, OIIO::TypeFloat);
    spec.channelnames = { "height", "label" };
    spec.attribute("dfx:height_units", "pixels");
    dst.reset(spec);
    float* out = static_cast<float*>(dst.localpixels());
    const float* smooth = static_cast<const float*>(height.localpixels());
    for (size_t p = 0; p < d2.size(); ++p) {
        out[2 * p] = mask[p] ? smooth[p] : 0.0f;  // ⊙ strokes: remove the filter's leakage
        out[2 * p + 1] = float(labels[p]);
    }
    return true;
}

}  // namespace glass
}  // namespace dfx
