// SPDX-License-Identifier: Apache-2.0
#include <dfx/proxy_surface.h>

#include <array>
#include <cmath>

#include <dfx/layouts.h>

using OIIO::ImageBuf;

namespace dfx {

bool
ProxySurface::init(const ImageBuf& proxy, std::string* error)
{
    const OIIO::ImageSpec& spec = proxy.spec();
    std::array<int, 7> index;
    if (!find_layout_channels(spec, k_proxy_layout, index, error)) {
        if (error)
            *error = "the proxy image " + *error;
        return false;
    }
    double hfov = 0, pitch = 0, roll = 0;
    if (!get_camera_metadata(spec, hfov, pitch, roll)) {
        if (error)
            *error = "the proxy image has no camera metadata (dfx:hfov, dfx:pitch, dfx:roll)";
        return false;
    }
    std::string why;
    if (!get_pose_metadata(spec, m_pose, m_posed, &why)) {
        if (error)
            *error = "the proxy image's " + why;
        return false;
    }
    m_width = spec.width;
    m_height = spec.height;
    m_camera = make_camera(spec, hfov, pitch, roll); // on the display window
    std::vector<float> all(size_t(m_width) * m_height * spec.nchannels);
    proxy.get_pixels(proxy.roi(), OIIO::TypeFloat, all.data());
    const size_t npix = size_t(m_width) * m_height;
    m_N.resize(npix * 3);
    m_P.resize(npix * 3);
    m_A.resize(npix);
    for (size_t i = 0; i < npix; ++i) {
        const float* px = &all[i * spec.nchannels];
        for (int c = 0; c < 3; ++c) {
            m_N[i * 3 + c] = px[index[c]];
            m_P[i * 3 + c] = px[index[3 + c]];
        }
        m_A[i] = px[index[6]];
    }
    return true;
}

Imath::V3d
ProxySurface::position_at(int x, int y) const
{
    const float* p = &m_P[(size_t(y) * m_width + x) * 3];
    return Imath::V3d(p[0], p[1], p[2]);
}

Imath::V3d
ProxySurface::normal_at(int x, int y) const
{
    const float* n = &m_N[(size_t(y) * m_width + x) * 3];
    return Imath::V3d(n[0], n[1], n[2]);
}

bool
ProxySurface::sample(
    double px, double py, Imath::V3d& position, Imath::V3d& normal, double min_coverage) const
{
    const double fx = px - 0.5, fy = py - 0.5;
    const int ix = int(std::floor(fx)), iy = int(std::floor(fy));
    const double tx = fx - ix, ty = fy - iy;
    const Imath::V3d ray = m_camera.ray_direction(px, py); // from the camera at the origin
    Imath::V3d p_sum(0.0), n_sum(0.0);
    double w_sum = 0.0;
    for (int b = 0; b <= 1; ++b)
        for (int a = 0; a <= 1; ++a) {
            const int x = ix + a, y = iy + b;
            if (x < 0 || y < 0 || x >= m_width || y >= m_height || coverage(x, y) < min_coverage)
                continue;
            const Imath::V3d p = position_at(x, y), n = normal_at(x, y);
            const double denom = ray.dot(n);
            if (std::abs(denom) < 1e-6)
                continue; // tangent plane seen edge-on
            const double t = p.dot(n) / denom; // ray ∩ tangent plane of that pixel
            if (!(t > 0.0))
                continue;
            const double w = (a ? tx : 1.0 - tx) * (b ? ty : 1.0 - ty) + 1e-9;
            p_sum += w * t * ray;
            n_sum += w * n;
            w_sum += w;
        }
    if (w_sum <= 0.0 || n_sum.length() <= 0.0)
        return false;
    position = p_sum / w_sum;
    normal = n_sum.normalized();
    return true;
}

void
ProxySurface::to_scene(MeshList& meshes) const
{
    if (m_posed)
        transform_meshes(meshes, m_pose.scene_from_dfx());
}

} // namespace dfx
