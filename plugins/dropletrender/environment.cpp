// SPDX-License-Identifier: Apache-2.0
#include "environment.h"

#include <cmath>

#include <dfx/latlong.h>

namespace dfx::render {

bool
EnvironmentMap::load(const OIIO::ImageBuf& pano, std::string* error)
{
    const OIIO::ImageSpec& spec = pano.spec();
    if (!pano.initialized() || spec.width < 2 || spec.height < 2) {
        if (error)
            *error = "the panorama is empty";
        return false;
    }
    if (spec.nchannels < 3) {
        if (error)
            *error = "the panorama has " + std::to_string(spec.nchannels)
                + " channel(s); RGB is needed";
        return false;
    }
    m_width = spec.width;
    m_height = spec.height;
    m_levels.assign(1, Level());
    m_levels[0].width = m_width;
    m_levels[0].height = m_height;
    std::vector<float>& texels = m_levels[0].texels;
    texels.assign(size_t(m_width) * m_height * 3, 0.0f);
    std::vector<float> row(size_t(m_width) * 3);
    m_bad_texels = 0;
    for (int y = 0; y < m_height; ++y) {
        OIIO::ROI roi(spec.x, spec.x + m_width, spec.y + y, spec.y + y + 1, 0, 1, 0, 3);
        pano.get_pixels(roi, OIIO::TypeFloat, row.data());
        for (int x = 0; x < m_width; ++x) {
            bool bad = false;
            for (int c = 0; c < 3; ++c) {
                float v = row[3 * x + c];
                if (!std::isfinite(v) || v < 0.0f) {
                    v = 0.0f;
                    bad = true;
                }
                texels[3 * (size_t(y) * m_width + x) + c] = v;
            }
            m_bad_texels += bad;
        }
    }
    build_pyramid();
    return true;
}

void
EnvironmentMap::build_pyramid()
{
    // Each level halves both sizes; a texel is the solid-angle weighted mean
    // of the (up to) 2×2 texels it covers, so a level keeps the map's power.
    while (m_levels.back().width > 1 || m_levels.back().height > 1) {
        const Level& fine = m_levels.back();
        Level coarse;
        coarse.width = std::max(1, fine.width / 2);
        coarse.height = std::max(1, fine.height / 2);
        coarse.texels.assign(size_t(coarse.width) * coarse.height * 3, 0.0f);
        const int fx = fine.width / coarse.width, fy = fine.height / coarse.height;
        for (int y = 0; y < coarse.height; ++y)
            for (int x = 0; x < coarse.width; ++x) {
                double acc[3] = { 0, 0, 0 }, wsum = 0;
                for (int j = 0; j < fy; ++j) {
                    const int yy = std::min(fine.height - 1, y * fy + j);
                    const double w = latlong_texel_solid_angle(yy, fine.width, fine.height);
                    for (int i = 0; i < fx; ++i) {
                        const V3f L = fine.texel(std::min(fine.width - 1, x * fx + i), yy);
                        for (int c = 0; c < 3; ++c)
                            acc[c] += w * L[c];
                        wsum += w;
                    }
                }
                for (int c = 0; c < 3; ++c)
                    coarse.texels[3 * (size_t(y) * coarse.width + x) + c]
                        = wsum > 0 ? float(acc[c] / wsum) : 0.0f;
            }
        m_levels.push_back(std::move(coarse));
    }
}

V3f
EnvironmentMap::Level::bilinear(double s, double t) const
{
    // Texel centres sit at (i + ½)/W; wrap in s (longitude), clamp in t.
    const double fx = s * width - 0.5, fy = t * height - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    auto wrap = [this](int x) { return ((x % width) + width) % width; };
    auto clampy = [this](int y) { return std::clamp(y, 0, height - 1); };
    const int xa = wrap(x0), xb = wrap(x0 + 1), ya = clampy(y0), yb = clampy(y0 + 1);
    return (1.0f - wy) * ((1.0f - wx) * texel(xa, ya) + wx * texel(xb, ya))
        + wy * ((1.0f - wx) * texel(xa, yb) + wx * texel(xb, yb));
}

void
EnvironmentMap::set_yaw(double yaw_radians)
{
    m_yaw = yaw_radians;
    const double c = std::cos(yaw_radians), s = std::sin(yaw_radians);
    m_pano_from_world = Imath::M33d(c, 0, -s, 0, 1, 0, s, 0, c); // R_y(−yaw), latlong.h
}

V3f
EnvironmentMap::lookup(const V3f& d, float radius) const
{
    const Imath::V2d st = latlong_from_direction(Imath::V3d(d.x, d.y, d.z), m_yaw);
    // The level whose texel height (π / height radians) equals the cone's
    // diameter; below one texel the full map, bilinear.
    const float texel0 = float(M_PI) / float(m_height);
    const float level = radius > 0.0f ? std::log2(std::max(1.0f, 2.0f * radius / texel0)) : 0.0f;
    if (level <= 0.0f)
        return m_levels[0].bilinear(st.x, st.y);
    const int top = int(m_levels.size()) - 1;
    const int l0 = std::min(top, int(level));
    const int l1 = std::min(top, l0 + 1);
    const float f = std::min(1.0f, level - float(l0));
    const V3f a = m_levels[l0].bilinear(st.x, st.y);
    return f > 0.0f && l1 != l0 ? (1.0f - f) * a + f * m_levels[l1].bilinear(st.x, st.y) : a;
}

bool
EnvironmentMap::project_sh9(Sh9& coeffs, std::string* error) const
{
    OIIO::ImageBuf map(OIIO::ImageSpec(m_width, m_height, 3, OIIO::TypeFloat));
    map.set_pixels(map.roi(), OIIO::TypeFloat, m_levels[0].texels.data());
    return sh9_project(map, coeffs, error);
}

} // namespace dfx::render
