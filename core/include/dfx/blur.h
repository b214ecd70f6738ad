// SPDX-License-Identifier: Apache-2.0
// Gaussian blurs shared by the operators (docs/design.md §1):
//  - gaussian_blur: a float field (height fields, masks) blurred in place by a
//    normalised, separable Gaussian of standard deviation σ pixels, kernel
//    radius ⌈3σ⌉, outside the field counting as 0;
//  - gaussian_blur_image: an ImageBuf blurred with OIIO's "gaussian" kernel of
//    a given *width* (σ = width/4, as `oiiotool --blur WxW`), separably.
#pragma once

#include <vector>

#include <OpenImageIO/imagebuf.h>

namespace dfx {

/// Blur the width×height row-major `field` in place: horizontal pass, then
/// vertical, accumulated in double. σ ≤ 0 leaves it unchanged. nthreads = 1
/// runs serially on the calling thread (for callers already in a parallel
/// loop); 0 uses every core. The result does not depend on the thread count.
void gaussian_blur(
    std::vector<float>& field, int width, int height, double sigma, int nthreads = 0);

/// Blur the pixels of `src` inside `roi` (default: all of it) with OIIO's
/// normalised Gaussian of `width` pixels, as the product of its horizontal
/// and vertical 1-D kernels. `dst` becomes a float image of src's size, zero
/// outside `roi`; the horizontal pass covers `roi` grown by the kernel's half
/// height, so inside `roi` the result equals a full-frame blur.
bool gaussian_blur_image(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, float width,
    OIIO::ROI roi = {}, int nthreads = 0);

} // namespace dfx
