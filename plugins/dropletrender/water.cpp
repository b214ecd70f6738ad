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

// water_pass's steps, in its order.

// The nodes, one every k_water_step pixels: a node stands for the
// k_water_step² block of pixels at its corner and is under water when one of
// them is (so every wet pixel has a node). Returns the wet nodes' indices;
// pixel_of[k] is node k's corner pixel, first_wet[k] its first wet pixel.
std::vector<uint32_t>
Renderer::wet_water_nodes(std::vector<size_t>& pixel_of, std::vector<size_t>& first_wet) const
{
    const size_t nodes = size_t(m_water_nx) * m_water_ny;
    std::vector<uint32_t> wet; // node index
    pixel_of.assign(nodes, 0);
    first_wet.assign(nodes, 0);
    for (int gy = 0; gy < m_water_ny; ++gy)
        for (int gx = 0; gx < m_water_nx; ++gx) {
            const size_t k = size_t(gy) * m_water_nx + gx;
            pixel_of[k] = size_t(gy * k_water_step) * m_width + size_t(gx * k_water_step);
            bool any = false;
            for (int dy = 0; dy < k_water_step && !any; ++dy)
                for (int dx = 0; dx < k_water_step && !any; ++dx) {
                    const int x = gx * k_water_step + dx, y = gy * k_water_step + dy;
                    if (x >= m_width || y >= m_height)
                        continue;
                    const size_t i = size_t(y) * m_width + x;
                    if (m_pix_wet[i] && m_pix_a[i] > 0.0f)
                        any = true, first_wet[k] = i;
                }
            if (any)
                wet.push_back(uint32_t(k));
        }
    return wet;
}

// The sky through the water surface at each wet node, D_sky = (π/N)·Σ L over
// its `rays` lighting paths (`direct`, by node), and the returns the surface
// sends back to the leaf, listed per wet node (`returns`, by wet index).
void
Renderer::water_direct(const std::vector<uint32_t>& wet, const std::vector<size_t>& pixel_of,
    int rays, std::vector<V3f>& direct,
    std::vector<std::vector<std::pair<uint32_t, float>>>& returns) const
{
    tbb::parallel_for(tbb::blocked_range<size_t>(0, wet.size(), 16), [&](const auto& r) {
        for (size_t j = r.begin(); j != r.end(); ++j) {
            // The node stands for the wet pixels of its k_water_step² block:
            // its paths start from them in turn, so a block on a contact line
            // weighs its rim pixels (where the surface traps most) by area.
            const size_t i = pixel_of[wet[j]];
            size_t starts[k_water_step * k_water_step];
            int count = 0;
            for (int dy = 0; dy < k_water_step; ++dy)
                for (int dx = 0; dx < k_water_step; ++dx) {
                    const size_t x = i % m_width + dx, y = i / m_width + dy;
                    if (x < size_t(m_width) && y < size_t(m_height)) {
                        const size_t q = y * m_width + x;
                        if (m_pix_wet[q] && m_pix_a[q] > 0.0f)
                            starts[count++] = q;
                    }
                }
            Sampler rng { m_settings.seed, uint64_t(i), 0x7761746572ULL << 24 };
            rng.water_returns = &returns[j];
            const float rot1 = rng.next(), rot2 = rng.next();
            V3f sum(0);
            for (int k = 0; k < rays; ++k) {
                float u1 = (float(k) + 0.5f) / float(rays) + rot1;
                float u2 = radical_inverse2(uint32_t(k)) + rot2;
                u1 -= std::floor(u1);
                u2 -= std::floor(u2);
                const size_t q = starts[k % count];
                const PathRay ray { offset_ray_origin(m_pix_p[q], m_pix_n[q]),
                    sample_cosine(m_pix_n[q], u1, u2), {} };
                sum += trace(ray, m_settings.ior, 1, 1.0f, 1, PathKind::Lighting, rng);
            }
            direct[wet[j]] = sum * (k_pi_f / float(rays));
        }
    });
}

// E = D + T·(a ⊙ E) on the wet nodes, by iteration (at most 32 sweeps, until
// no node changes by more than 1e-6 relative).
std::vector<V3f>
Renderer::solve_water(const std::vector<V3f>& d, const std::vector<uint32_t>& wet,
    const std::vector<size_t>& first_wet,
    const std::vector<std::vector<std::pair<uint32_t, float>>>& returns, int rays) const
{
    const size_t nodes = size_t(m_water_nx) * m_water_ny;
    std::vector<V3f> e = d, next(nodes, V3f(0));
    for (int iteration = 0; iteration < 32; ++iteration) {
        std::atomic<bool> moved { false };
        tbb::parallel_for(tbb::blocked_range<size_t>(0, wet.size(), 256), [&](const auto& r) {
            bool local_moved = false;
            for (size_t j = r.begin(); j != r.end(); ++j) {
                const uint32_t k = wet[j];
                V3f v = d[k];
                for (const auto& [target, w] : returns[j])
                    v += (w / float(rays)) * cw_mul(m_pix_albedo[first_wet[target]], e[target]);
                const V3f change = v - e[k];
                if (std::max({ std::fabs(change.x), std::fabs(change.y), std::fabs(change.z) })
                    > 1e-6f * std::max({ v.x, v.y, v.z, 1e-12f }))
                    local_moved = true;
                next[k] = v;
            }
            if (local_moved)
                moved = true;
        });
        for (uint32_t k : wet)
            e[k] = next[k];
        if (!moved)
            break;
    }
    return e;
}

// The sun's first arrival at each wet node: the caustic under water, the mean
// over the node's wet pixels.
std::vector<V3f>
Renderer::water_sun(const std::vector<uint32_t>& wet) const
{
    const size_t nodes = size_t(m_water_nx) * m_water_ny;
    std::vector<V3f> sun(nodes, V3f(0));
    for (uint32_t k : wet) {
        const int gx = int(k % uint32_t(m_water_nx)), gy = int(k / uint32_t(m_water_nx));
        V3f sum(0);
        int count = 0;
        for (int dy = 0; dy < k_water_step; ++dy)
            for (int dx = 0; dx < k_water_step; ++dx) {
                const int x = gx * k_water_step + dx, y = gy * k_water_step + dy;
                if (x >= m_width || y >= m_height)
                    continue;
                const size_t i = size_t(y) * m_width + x;
                if (m_pix_wet[i] && m_pix_a[i] > 0.0f)
                    sum += m_pix_caustic[i], ++count;
            }
        sun[k] = count ? sum / float(count) : V3f(0);
    }
    return sun;
}

// The trapped sun light of the nodes added to the caustic of every wet pixel,
// bilinearly; its share of the first arrival goes to `stats`.
void
Renderer::add_trapped_sun(const std::vector<V3f>& trapped, DropletRenderStats& stats)
{
    double gain[3] = { 0, 0, 0 }, first[3] = { 0, 0, 0 };
    for (int y = 0; y < m_height; ++y)
        for (int x = 0; x < m_width; ++x) {
            const size_t i = size_t(y) * m_width + x;
            if (!m_pix_wet[i] || m_pix_a[i] <= 0.0f)
                continue;
            const float fx = float(x) / k_water_step, fy = float(y) / k_water_step;
            const int x0 = int(fx), y0 = int(fy);
            const float wx = fx - x0, wy = fy - y0;
            V3f sum(0);
            float wsum = 0;
            for (int dy = 0; dy < 2; ++dy)
                for (int dx = 0; dx < 2; ++dx) {
                    const int gx = x0 + dx, gy = y0 + dy;
                    if (gx >= m_water_nx || gy >= m_water_ny)
                        continue;
                    const size_t k = size_t(gy) * m_water_nx + gx;
                    if (!m_sky_wet_ok[k])
                        continue;
                    const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
                    sum += w * trapped[k];
                    wsum += w;
                }
            if (wsum > 1e-3f) {
                const V3f add = sum / wsum;
                for (int c = 0; c < 3; ++c)
                    gain[c] += add[c], first[c] += m_pix_caustic[i][c];
                m_pix_caustic[i] += add;
            }
        }
    for (int c = 0; c < 3; ++c)
        stats.sun_trapped_fraction[c] = first[c] > 0 ? gain[c] / first[c] : 0.0;
}

void
Renderer::water_pass(DropletRenderStats& stats)
{
    // The light the water surface traps on the leaf under a droplet, on nodes
    // every k_water_step pixels whose proxy point is under water. From each
    // node q, N cosine-distributed lighting paths (a Hammersley set rotated
    // per node) give the sky through the water surface D_sky(q) = (π/N)·Σ L,
    // and list the paths the surface sends back to the leaf at q_r with
    // throughput w_r: the leaf there reflects (a/π)·E(q_r), so
    //   E(q) = D(q) + Σ_r (w_r/N)·a(q_r)·E(q_r),
    // a fixed point found by iteration (the operator's norm is ≤ a·R̄_int < 1).
    // It is solved for the sky (the map the camera reads) and for the sun,
    // whose first arrival D_sun is the photons' caustic under water: what the
    // trapping adds to it, E_sun − D_sun, is smooth (diffuse light), so it is
    // added to the caustic of the wet pixels from the nodes bilinearly.
    if (!m_settings.caustics || m_droplets.empty())
        return;
    m_water_nx = (m_width + k_water_step - 1) / k_water_step;
    m_water_ny = (m_height + k_water_step - 1) / k_water_step;
    const size_t nodes = size_t(m_water_nx) * m_water_ny;
    std::vector<size_t> pixel_of, first_wet;
    const std::vector<uint32_t> wet = wet_water_nodes(pixel_of, first_wet);
    if (wet.empty())
        return;
    const int rays = std::max(1, int(std::lround(m_settings.water_rays * m_sample_scale)));
    std::vector<V3f> direct(nodes, V3f(0));
    std::vector<std::vector<std::pair<uint32_t, float>>> returns(wet.size());
    water_direct(wet, pixel_of, rays, direct, returns);
    m_sky_wet_ok.assign(nodes, 0);
    for (uint32_t k : wet)
        m_sky_wet_ok[k] = 1;
    // The node a return lands on: the nearest one under water, else the node
    // the path left (outside the image, or a sliver between nodes).
    auto node_of = [&](uint32_t pixel, uint32_t from) -> uint32_t {
        if (pixel == uint32_t(-1))
            return from;
        const int x = int(pixel % uint32_t(m_width)), y = int(pixel / uint32_t(m_width));
        const int gx = x / k_water_step, gy = y / k_water_step; // the block it lies in
        const uint32_t k = uint32_t(gy * m_water_nx + gx);
        return m_sky_wet_ok[k] ? k : from;
    };
    for (size_t j = 0; j < wet.size(); ++j)
        for (auto& ret : returns[j])
            ret.first = node_of(ret.first, wet[j]);
    if (m_settings.env_occlusion)
        m_sky_wet = solve_water(direct, wet, first_wet, returns, rays);
    // The sun: the caustic under water at the nodes (mean of the node's wet
    // pixels), its trapped part added to every wet pixel.
    const std::vector<V3f> sun = water_sun(wet);
    std::vector<V3f> trapped = solve_water(sun, wet, first_wet, returns, rays);
    for (uint32_t k : wet)
        trapped[k] -= sun[k];
    add_trapped_sun(trapped, stats);
    stats.wet_pixels = wet.size();
    stats.water_rays = rays;
}

} // namespace dfx::render
