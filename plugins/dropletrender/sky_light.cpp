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
            continue; // outside this droplet's sky-light footprint
        const V3f to_centre = m_sphere_centre[j] - p;
        const float d = to_centre.length(), R = m_sphere_radius[j];
        if (d <= R * 1.0001f)
            continue; // inside the bounding sphere: no cone (under water is handled apart)
        const V3f axis = to_centre / d;
        const float sin_max = R / d, cos_max = std::sqrt(std::max(0.0f, 1 - sin_max * sin_max));
        if (axis.dot(n) < -sin_max)
            continue; // the droplet is entirely below this point's horizon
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
                : trace(ray, m_settings.ior, 0, std::min(1.0f, m_settings.cutoff / 0.05f), 0,
                    PathKind::Lighting, rng, &h);
            delta += (solid_angle * cos_n / rays) * (through - sky_radiance(dir, sample_radius));
        }
    }
    return delta;
}

bool
Renderer::near_droplet(const V3f& p, int px, int py) const
{
    const int tx = std::clamp(px / k_tile, 0, m_tiles_x - 1),
              ty = std::clamp(py / k_tile, 0, m_tiles_y - 1);
    for (int j : m_tile_droplets[size_t(ty) * m_tiles_x + tx])
        if ((m_sphere_centre[j] - p).length2()
            < k_sky_near * k_sky_near * m_sphere_radius[j] * m_sphere_radius[j])
            return true;
    return false;
}

V3f
Renderer::pixel_sky_delta(size_t i, int x, int y) const
{
    Sampler env_rng { m_settings.seed, uint64_t(i), 0x656e76ULL << 32 };
    return env_delta(m_pix_p[i], m_pix_n[i], x, y, env_rng);
}

// ΔE_env is smooth away from the droplets: it is sampled on a grid of nodes
// every `env_step` pixels and interpolated bilinearly, except where a node is
// missing (off the proxy) or the pixel is within k_sky_near bounding radii of
// a droplet (steep there), which are computed at the pixel.
void
Renderer::sky_grid_pass(
    SkyGrid& grid, const std::vector<uint8_t>& mask, DropletRenderStats& stats) const
{
    const int W = m_width, H = m_height;
    const int g = std::max(1, m_settings.env_step);
    grid.step = g;
    grid.nx = (W - 1) / g + 1, grid.ny = (H - 1) / g + 1;
    grid.delta.assign(size_t(grid.nx) * grid.ny, V3f(0));
    grid.ok.assign(size_t(grid.nx) * grid.ny, 0);
    grid.used = g > 1 && m_settings.env_occlusion;
    const auto t0 = std::chrono::steady_clock::now();
    const size_t r0 = rays_cast();
    if (grid.used) {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, grid.ny, 1), [&](const tbb::blocked_range<int>& r) {
                for (int gy = r.begin(); gy != r.end(); ++gy)
                    for (int gx = 0; gx < grid.nx; ++gx) {
                        const int x = gx * g, y = gy * g;
                        const size_t i = size_t(y) * W + x;
                        const size_t k = size_t(gy) * grid.nx + gx;
                        if (m_pix_a[i] <= 0.0f || near_droplet(m_pix_p[i], x, y))
                            continue;
                        grid.ok[k] = 1;
                        if (mask[i] & k_fp_env)
                            grid.delta[k] = pixel_sky_delta(i, x, y);
                    }
            });
    }
    stats.sky_grid_seconds
        = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stats.sky_grid_rays = rays_cast() - r0;
}

V3f
Renderer::sky_delta(
    const SkyGrid& grid, const std::vector<uint8_t>& mask, size_t i, int x, int y) const
{
    if (!(mask[i] & k_fp_env) || !m_settings.env_occlusion)
        return V3f(0);
    if (!grid.used)
        return pixel_sky_delta(i, x, y);
    const int g = grid.step, gnx = grid.nx;
    const int gx = x / g, gy = y / g;
    if (x % g == 0 && y % g == 0 && grid.ok[size_t(gy) * gnx + gx])
        return grid.delta[size_t(gy) * gnx + gx];
    if (gx + 1 < gnx && gy + 1 < grid.ny && !near_droplet(m_pix_p[i], x, y)) {
        const size_t k00 = size_t(gy) * gnx + gx, k10 = k00 + 1, k01 = k00 + gnx, k11 = k01 + 1;
        if (grid.ok[k00] && grid.ok[k10] && grid.ok[k01] && grid.ok[k11]) {
            const float fx = float(x - gx * g) / g, fy = float(y - gy * g) / g;
            return (1 - fy) * ((1 - fx) * grid.delta[k00] + fx * grid.delta[k10])
                + fy * ((1 - fx) * grid.delta[k01] + fx * grid.delta[k11]);
        }
    }
    return pixel_sky_delta(i, x, y);
}

} // namespace dfx::render
