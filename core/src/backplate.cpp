// SPDX-License-Identifier: Apache-2.0
#include <dfx/backplate.h>

#include <algorithm>
#include <cmath>

namespace dfx {

using Imath::V3f;

void
Backplate::load(const OIIO::ImageBuf& photo)
{
    m_levels.clear();
    const OIIO::ImageSpec& ps = photo.spec();
    Level base;
    base.width = ps.width, base.height = ps.height;
    base.rgb.resize(size_t(ps.width) * ps.height * 3);
    OIIO::ROI roi = photo.roi();
    roi.chbegin = 0, roi.chend = 3;
    photo.get_pixels(roi, OIIO::TypeFloat, base.rgb.data());
    for (float& v : base.rgb)
        v = std::isfinite(v) && v > 0.0f ? v : 0.0f;
    m_levels.push_back(std::move(base));
    // Each level halves both sizes (rounding up), each texel the mean of the
    // up to 2×2 it covers.
    while (m_levels.back().width > 1 || m_levels.back().height > 1) {
        const Level& fine = m_levels.back();
        Level coarse;
        coarse.width = (fine.width + 1) / 2, coarse.height = (fine.height + 1) / 2;
        coarse.rgb.assign(size_t(coarse.width) * coarse.height * 3, 0.0f);
        for (int y = 0; y < coarse.height; ++y)
            for (int x = 0; x < coarse.width; ++x) {
                float acc[3] = { 0, 0, 0 };
                int n = 0;
                for (int j = 2 * y; j < std::min(fine.height, 2 * y + 2); ++j)
                    for (int i = 2 * x; i < std::min(fine.width, 2 * x + 2); ++i, ++n)
                        for (int c = 0; c < 3; ++c)
                            acc[c] += fine.rgb[3 * (size_t(j) * fine.width + i) + c];
                for (int c = 0; c < 3; ++c)
                    coarse.rgb[3 * (size_t(y) * coarse.width + x) + c] = acc[c] / float(n);
            }
        m_levels.push_back(std::move(coarse));
    }
}

V3f
Backplate::Level::bilinear(double x, double y, double scale) const
{
    // Level-0 position (x, y) in this level's pixels, centres at i + ½.
    const double fx = x * scale - 0.5, fy = y * scale - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    auto at = [this](int i, int j) {
        i = std::clamp(i, 0, width - 1), j = std::clamp(j, 0, height - 1);
        const float* p = &rgb[3 * (size_t(j) * width + i)];
        return V3f(p[0], p[1], p[2]);
    };
    return (1.0f - wy) * ((1.0f - wx) * at(x0, y0) + wx * at(x0 + 1, y0))
        + wy * ((1.0f - wx) * at(x0, y0 + 1) + wx * at(x0 + 1, y0 + 1));
}

float
Backplate::lookup(const Camera& camera, const V3f& dir, float radius, V3f& L) const
{
    L = V3f(0);
    double px = 0, py = 0;
    // The camera sits at the world origin: a direction is a point at unit distance.
    if (m_levels.empty() || !camera.project(Imath::V3d(dir.x, dir.y, dir.z), px, py))
        return 0.0f;
    const Level& base = m_levels[0];
    const double edge = std::min({ px, py, base.width - px, base.height - py });
    const double fade = border * std::min(base.width, base.height);
    if (!(edge > 0.0))
        return 0.0f;
    const float w = float(std::min(1.0, edge / fade));
    // The level whose pixel matches the cone's diameter on the image.
    const float size = 2.0f * radius * float(camera.focal_pixels);
    const float level = size > 1.0f ? std::log2(size) : 0.0f;
    const int top = int(m_levels.size()) - 1;
    const int l0 = std::min(top, int(level)), l1 = std::min(top, l0 + 1);
    const float f = std::min(1.0f, level - float(l0));
    L = m_levels[l0].bilinear(px, py, std::ldexp(1.0, -l0));
    if (f > 0.0f && l1 != l0)
        L = (1.0f - f) * L + f * m_levels[l1].bilinear(px, py, std::ldexp(1.0, -l1));
    return w;
}

} // namespace dfx
