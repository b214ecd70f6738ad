// SPDX-License-Identifier: Apache-2.0
// Fixtures of the resting and smooth tests: stroke images of discs, turned
// into height fields by the real StrokeToHeightfield, over the analytic
// proxies of proxy_fixtures.h.
#pragma once

#include <vector>

#include <OpenImageIO/imagebuf.h>

#include "proxy_fixtures.h"
#include "stroke_to_heightfield.h"

namespace fixtures {

struct Disc {
    double cx, cy, radius;
};

inline OIIO::ImageBuf
disc_strokes(int w, int h, const std::vector<Disc>& discs)
{
    OIIO::ImageBuf buf(OIIO::ImageSpec(w, h, 1, OIIO::TypeFloat));
    std::vector<float> v(size_t(w) * h, 0.0f);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (const Disc& d : discs) {
                const double dx = x + 0.5 - d.cx, dy = y + 0.5 - d.cy;
                if (dx * dx + dy * dy <= d.radius * d.radius)
                    v[size_t(y) * w + x] = 1.0f;
            }
    buf.set_pixels(buf.roi(), OIIO::TypeFloat, v.data());
    return buf;
}

inline OIIO::ImageBuf
heightfield_of(const OIIO::ImageBuf& strokes)
{
    return dfx::stroke_to_heightfield(strokes).heightfield;
}

/// Σ_pixels h (pixels³ of volume before world scaling).
inline double
height_sum(const OIIO::ImageBuf& heightfield, int label = -1)
{
    const int w = heightfield.spec().width, h = heightfield.spec().height;
    std::vector<float> v(size_t(w) * h * 2);
    heightfield.get_pixels(heightfield.roi(), OIIO::TypeFloat, v.data());
    double sum = 0;
    for (size_t i = 0; i < size_t(w) * h; ++i)
        if (label < 0 || int(v[2 * i + 1]) == label)
            sum += v[2 * i];
    return sum;
}

} // namespace fixtures
