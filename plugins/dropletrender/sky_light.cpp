// SPDX-License-Identifier: Apache-2.0
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "renderer.h"

namespace dfx::render {

V3f
Renderer::env_delta(const V3f& p, const V3f& n, int px, int py, Sampler& rng) const
{
    // ΔE_env = Σ_j ∫_{cone of droplet j} (L_through − L_sky)(n·ω) dω over the
    // droplets whose sky-light box holds this pixel, with directions of a
    // Hammersley set over the cone of its bounding sphere (pdf 1/Ω_j),
    // randomly rotated per pixel and droplet (Cranley–Patterson): stratified
    // for any count, and the count grows with spp so the error falls with it.
    // A ray that meets another droplet first belongs to that droplet's cone,
    // so nothing counts twice. L_through is a lighting path (it sees the same
    // sky as L_sky), so a droplet only changes E_sky by what it blocks,
    // reflects and refracts.
    V3f delta(0);
    if (!m_settings.env_occlusion || m_tile_droplets.empty())
        return delta;
    const int tx = std::clamp(px / k_tile, 0, m_tiles_x - 1),
              ty = std::clamp(py / k_tile, 0, m_tiles_y - 1);
    const V3f org = offset_ray_origin(p, n);
    const int count = m_cone_rays;
    for (int j : m_tile_droplets[size_t(ty) * m_tiles_x + tx]) {
        const std::array<int, 4>& box = m_env_box[j];
        if (px < box[0] || px > box[2] || py < box[1] || py > box[3])
            continue;  // outside this droplet's sky-light footprint
        const V3f to_centre = m_sphere_centre[j] - p;
        const float d = to_centre.length(), R = m_sphere_radius[j];
        if (d <= R * 1.0001f)
            continue;  // inside the bounding sphere: no cone (under water is handled apart)
        const V3f axis = to_centre / d;
        const float sin_max = R / d, cos_max = std::sqrt(std::max(0.0f, 1 - sin_max * sin_max));
        if (axis.dot(n) < -sin_max)
            continue;  // the droplet is entirely below this point's horizon
        const float solid_angle = 2.0f * k_pi_f * (1.0f - cos_max);
        // Rays in proportion to what the droplet can change: the full count
        // from (R/d)² ≥ 0.1 (d ≤ 3.2 R) down to one ray for distant droplets.
        const int rays = std::clamp(int(std::ceil(count * sin_max * sin_max / 0.1f)), 1, count);
        const float rot1 = rng.next(), rot2 = rng.next();
        const float half_angle = std::asin(std::min(1.0f, sin_max));
        const float sample_radius = std::sqrt(solid_angle / (k_pi_f * float(rays)));
        for (int k = 0; k < rays; ++k) {
            float u1 = (float(k) + 0.5f) / float(rays) + rot1;
            float u2 = radical_inverse2(uint32_t(k)) + rot2;
            u1 -= std::floor(u1);
            u2 -= std::floor(u2);
            const V3f dir = sample_cone(axis, half_angle, u1, u2);
            const float cos_n = dir.dot(n);
            if (cos_n <= 0.0f)
                continue;
            const Hit h = intersect(m_scene_drops, org, dir);
            if (!h.valid || h.geom != unsigned(1 + j))
                continue;
            // caustics=0: no light reaches the proxy through the droplets at all
            // (as a renderer whose glass blocks shadow rays, e.g. Cycles without
            // caustics), so the sky seen through a droplet is lost too.
            PathRay ray { org, dir, {} };
            ray.fp.lighting_radius = sample_radius;
            const V3f through = !m_settings.caustics ? V3f(0)
                                : m_settings.dispersion
                                    ? trace_dispersive(ray, PathKind::Lighting, rng, &h)
                                    : trace(ray, m_settings.ior, 0,
                                            std::min(1.0f, m_settings.cutoff / 0.05f), 0,
                                            PathKind::Lighting, rng, &h);
            delta += (solid_angle * cos_n / rays) * (through - sky_radiance(dir, sample_radius));
        }
    }
    return delta;
}

}  // namespace dfx::render
