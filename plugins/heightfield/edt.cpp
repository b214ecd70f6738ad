// SPDX-License-Identifier: Apache-2.0
#include "edt.h"

#include <dfx/parallel.h>

#include <algorithm>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace dfx {

namespace {

constexpr double k_inf = std::numeric_limits<double>::infinity();

} // namespace

void
distance_transform_1d(
    const double* f, int n, double* d, std::vector<int>& sites, std::vector<double>& bounds)
{
    // Felzenszwalb & Huttenlocher 2012, Algorithm 1, with sites where f = +inf
    // skipped (a sentinel such as 1e20 would lose precision in the intersection).
    sites.resize(size_t(n) + 1);
    bounds.resize(size_t(n) + 2);
    int k = -1;
    for (int q = 0; q < n; ++q) {
        if (f[q] == k_inf)
            continue;
        if (k < 0) {
            k = 0;
            sites[0] = q;
            bounds[0] = -k_inf;
            bounds[1] = k_inf;
            continue;
        }
        double s;
        for (;;) {
            const int p = sites[k];
            // Abscissa where the parabolas rooted at p and q intersect.
            s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * q - 2.0 * p);
            if (s <= bounds[k])
                --k; // parabola p is hidden by q; bounds[0] = -inf stops this at k = 0
            else
                break;
        }
        ++k;
        sites[k] = q;
        bounds[k] = s;
        bounds[k + 1] = k_inf;
    }
    if (k < 0) {
        std::fill(d, d + n, k_inf);
        return;
    }
    k = 0;
    for (int q = 0; q < n; ++q) {
        while (bounds[k + 1] < q)
            ++k;
        const double dq = double(q) - sites[k];
        d[q] = dq * dq + f[sites[k]];
    }
}

void
squared_distance_transform(
    const uint8_t* mask, int width, int height, std::vector<double>& squared, int nthreads)
{
    squared.assign(size_t(width) * height, 0.0);
    if (width <= 0 || height <= 0)
        return;
    // Every 1-D line is padded with one background site at each end, so the
    // image border counts as background (docs/design.md §5).
    run_with_threads(nthreads, [&] {
        // Pass 1: columns. With a binary input (f = 0 or +inf) the 1-D
        // transform of a column is the squared distance to the nearest
        // background pixel of that column (the padding rows −1 and height are
        // background), so two scans over rows suffice; they run on row-major
        // memory for all columns at once (cache-friendly) and are exact.
        tbb::parallel_for(
            tbb::blocked_range<int>(0, width, 256), [&](const tbb::blocked_range<int>& r) {
                const int x0 = r.begin(), x1 = r.end();
                std::vector<int> last(size_t(x1 - x0));
                // Downwards: distance to the nearest background at or above.
                std::fill(last.begin(), last.end(), -1);
                for (int y = 0; y < height; ++y) {
                    const uint8_t* m = mask + size_t(y) * width;
                    double* out = squared.data() + size_t(y) * width;
                    for (int x = x0; x < x1; ++x) {
                        if (!m[x])
                            last[size_t(x - x0)] = y;
                        out[x] = double(y - last[size_t(x - x0)]);
                    }
                }
                // Upwards: the nearest background at or below, then square.
                std::fill(last.begin(), last.end(), height);
                for (int y = height - 1; y >= 0; --y) {
                    const uint8_t* m = mask + size_t(y) * width;
                    double* out = squared.data() + size_t(y) * width;
                    for (int x = x0; x < x1; ++x) {
                        if (!m[x])
                            last[size_t(x - x0)] = y;
                        const double d = std::min(out[x], double(last[size_t(x - x0)] - y));
                        out[x] = d * d;
                    }
                }
            });
        // Pass 2: rows of the column result, FH lower envelope (exact).
        tbb::parallel_for(
            tbb::blocked_range<int>(0, height, 8), [&](const tbb::blocked_range<int>& r) {
                std::vector<double> f(size_t(width) + 2), d(size_t(width) + 2), bounds;
                std::vector<int> sites;
                for (int y = r.begin(); y < r.end(); ++y) {
                    double* row = squared.data() + size_t(y) * width;
                    const uint8_t* m = mask + size_t(y) * width;
                    if (std::none_of(m, m + width, [](uint8_t v) { return v != 0; }))
                        continue; // all background: already 0
                    f[0] = f[size_t(width) + 1] = 0.0;
                    std::copy(row, row + width, f.begin() + 1);
                    distance_transform_1d(f.data(), width + 2, d.data(), sites, bounds);
                    std::copy(d.begin() + 1, d.begin() + 1 + width, row);
                }
            });
    });
}

int
label_components(const uint8_t* mask, int width, int height, std::vector<int32_t>& labels)
{
    labels.assign(size_t(width) * height, 0);
    std::vector<int64_t> stack;
    int count = 0;
    for (int y0 = 0; y0 < height; ++y0)
        for (int x0 = 0; x0 < width; ++x0) {
            const size_t seed = size_t(y0) * width + x0;
            if (!mask[seed] || labels[seed])
                continue;
            ++count;
            labels[seed] = count;
            stack.assign(1, int64_t(seed));
            // Flood fill over the 8 neighbours.
            while (!stack.empty()) {
                const int64_t index = stack.back();
                stack.pop_back();
                const int x = int(index % width), y = int(index / width);
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int nx = x + dx, ny = y + dy;
                        if (nx < 0 || ny < 0 || nx >= width || ny >= height)
                            continue;
                        const size_t n = size_t(ny) * width + nx;
                        if (mask[n] && !labels[n]) {
                            labels[n] = count;
                            stack.push_back(int64_t(n));
                        }
                    }
            }
        }
    return count;
}

} // namespace dfx
