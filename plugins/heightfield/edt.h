// SPDX-License-Identifier: Apache-2.0
// Exact Euclidean distance transform and connected components of a binary
// mask (StrokeToHeightfield, docs/design.md §5; paper §5.2).
//
// Distance convention: for a pixel inside the mask, the Euclidean distance in
// pixels from its centre to the nearest centre of a background pixel. The image
// border counts as background: pixels just outside the image are background, so
// a mask pixel in the first column has distance 1. Background pixels get 0.
#pragma once

#include <cstdint>
#include <vector>

namespace dfx {

/// Squared EDT (px²) of `mask` (width×height, row-major, nonzero = inside),
/// Felzenszwalb–Huttenlocher, separable: columns first (for a binary input the
/// 1-D transform is the squared distance to the column's nearest background,
/// two scans), then the lower envelope of parabolas along rows; double
/// precision, exact (the squared distances are integers).
/// `squared` is resized to width·height. Threads over rows/columns
/// (nthreads = 0: all cores); the result does not depend on the thread count.
void squared_distance_transform(
    const uint8_t* mask, int width, int height, std::vector<double>& squared, int nthreads = 0);

/// One pass of the 1-D transform, exposed for tests: d[q] = min_p (q − p)² + f[p]
/// over p in [0, n), with f[p] = +inf for "no site". Work arrays are resized.
void distance_transform_1d(
    const double* f, int n, double* d, std::vector<int>& sites, std::vector<double>& bounds);

/// Connected components of the mask, 8-connected (pixels touching by an edge
/// or a corner belong together, the natural reading of a drawn stroke).
/// `labels` gets 0 for background and 1..count in raster order of each
/// component's first pixel. Returns count.
int label_components(const uint8_t* mask, int width, int height, std::vector<int32_t>& labels);

} // namespace dfx
