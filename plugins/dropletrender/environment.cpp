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
    m_texels.assign(size_t(m_width) * m_height * 3, 0.0f);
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
                m_texels[3 * (size_t(y) * m_width + x) + c] = v;
            }
            m_bad_texels += bad;
        }
    }
    return true;
}

V3f
EnvironmentMap::lookup(const V3f& d) const
{
    const Imath::V2d st = latlong_from_direction(Imath::V3d(d.x, d.y, d.z));
    // Texel centres sit at (i + ½)/W; wrap in s (longitude), clamp in t.
    const double fx = st.x * m_width - 0.5, fy = st.y * m_height - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    auto wrap = [this](int x) { return ((x % m_width) + m_width) % m_width; };
    auto clampy = [this](int y) { return std::clamp(y, 0, m_height - 1); };
    const int xa = wrap(x0), xb = wrap(x0 + 1), ya = clampy(y0), yb = clampy(y0 + 1);
    return (1.0f - wy) * ((1.0f - wx) * texel(xa, ya) + wx * texel(xb, ya))
           + wy * ((1.0f - wx) * texel(xa, yb) + wx * texel(xb, yb));
}

std::vector<float>
EnvironmentMap::project_sh9() const
{
    std::vector<double> acc(27, 0.0);
    for (int y = 0; y < m_height; ++y) {
        const double solid_angle = latlong_texel_solid_angle(y, m_width, m_height);
        const double t = (y + 0.5) / m_height;
        for (int x = 0; x < m_width; ++x) {
            const Imath::V3d d = direction_from_latlong((x + 0.5) / m_width, t);
            float basis[9];
            sh9_basis(V3f(float(d.x), float(d.y), float(d.z)), basis);
            const V3f L = texel(x, y);
            for (int k = 0; k < 9; ++k)
                for (int c = 0; c < 3; ++c)
                    acc[3 * k + c] += double(L[c]) * basis[k] * solid_angle;
        }
    }
    return std::vector<float>(acc.begin(), acc.end());
}

}  // namespace dfx::render
