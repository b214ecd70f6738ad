// SPDX-License-Identifier: Apache-2.0
#include <dfx/blur.h>

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imagebufalgo.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/parallel.h>

using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

namespace {

// One pass over rows [y0, y1): horizontal (tmp = K ∗ field along x) or vertical
// (field = K ∗ tmp along y); zero outside the field.
void
blur_rows_horizontal(const std::vector<float>& field, std::vector<float>& tmp, int width,
    const std::vector<double>& kernel, int radius, int y0, int y1)
{
    for (int y = y0; y < y1; ++y) {
        const float* src = field.data() + size_t(y) * width;
        float* out = tmp.data() + size_t(y) * width;
        for (int x = 0; x < width; ++x) {
            double acc = 0.0;
            const int k0 = std::max(-radius, -x), k1 = std::min(radius, width - 1 - x);
            for (int k = k0; k <= k1; ++k)
                acc += kernel[size_t(k + radius)] * src[x + k];
            out[x] = float(acc);
        }
    }
}

void
blur_rows_vertical(const std::vector<float>& tmp, std::vector<float>& field, int width, int height,
    const std::vector<double>& kernel, int radius, int y0, int y1)
{
    for (int y = y0; y < y1; ++y) {
        float* out = field.data() + size_t(y) * width;
        const int k0 = std::max(-radius, -y), k1 = std::min(radius, height - 1 - y);
        for (int x = 0; x < width; ++x) {
            double acc = 0.0;
            for (int k = k0; k <= k1; ++k)
                acc += kernel[size_t(k + radius)] * tmp[size_t(y + k) * width + x];
            out[x] = float(acc);
        }
    }
}

} // namespace

void
gaussian_blur(std::vector<float>& field, int width, int height, double sigma, int nthreads)
{
    if (sigma <= 0.0 || width <= 0 || height <= 0)
        return;
    const int radius = int(std::ceil(3.0 * sigma));
    std::vector<double> kernel(size_t(2 * radius + 1));
    double sum = 0.0;
    for (int k = -radius; k <= radius; ++k)
        sum += kernel[size_t(k + radius)] = std::exp(-0.5 * k * k / (sigma * sigma));
    for (double& w : kernel)
        w /= sum;
    std::vector<float> tmp(field.size());
    if (nthreads == 1) {
        blur_rows_horizontal(field, tmp, width, kernel, radius, 0, height);
        blur_rows_vertical(tmp, field, width, height, kernel, radius, 0, height);
        return;
    }
    run_with_threads(nthreads, [&] {
        using Range = tbb::blocked_range<int>;
        tbb::parallel_for(Range(0, height, 16), [&](const Range& r) {
            blur_rows_horizontal(field, tmp, width, kernel, radius, r.begin(), r.end());
        });
        tbb::parallel_for(Range(0, height, 16), [&](const Range& r) {
            blur_rows_vertical(tmp, field, width, height, kernel, radius, r.begin(), r.end());
        });
    });
}

bool
gaussian_blur_image(ImageBuf& dst, const ImageBuf& src, float width, ROI roi, int nthreads)
{
    namespace IBA = OIIO::ImageBufAlgo;
    if (!roi.defined())
        roi = src.roi();
    dst.reset(
        OIIO::ImageSpec(src.spec().width, src.spec().height, src.nchannels(), OIIO::TypeFloat));
    IBA::zero(dst);
    ImageBuf kx = IBA::make_kernel("gaussian", width, 1.0f);
    ImageBuf ky = IBA::make_kernel("gaussian", 1.0f, width);
    const int half = ky.spec().height / 2 + 1;
    ROI grown = roi;
    grown.ybegin = std::max(src.roi().ybegin, roi.ybegin - half);
    grown.yend = std::min(src.roi().yend, roi.yend + half);
    ImageBuf tmp(dst.spec());
    IBA::zero(tmp);
    if (!IBA::convolve(tmp, src, kx, true, grown, nthreads)
        || !IBA::convolve(dst, tmp, ky, true, roi, nthreads)) {
        if (!dst.has_error())
            dst.errorfmt("gaussian blur: {}", tmp.geterror());
        return false;
    }
    return true;
}

} // namespace dfx
