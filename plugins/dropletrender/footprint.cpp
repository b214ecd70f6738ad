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

// --- Footprint and camera pass ---------------------------------------------------

void
Renderer::footprint(std::vector<uint8_t>& mask)
{
    // Per-pixel flags of what can change there (k_fp_*): a camera ray may meet a
    // droplet (its screen box), a shadow ray may meet one (the box of its shadow
    // on the proxy), the sky light changes (the screen box grown by `margin` ×
    // its size), a caustic photon arrived. Each droplet's sky-light box is kept
    // so that ΔE_env only counts the droplets whose box holds the pixel
    // (m_tile_droplets lists them per tile; m_tile_casters lists the droplets
    // that may shade a tile).
    mask.assign(size_t(m_width) * m_height, 0);
    auto& tiles = m_tile_droplets;
    tiles.assign(size_t(m_tiles_x) * m_tiles_y, {});
    m_tile_casters.assign(size_t(m_tiles_x) * m_tiles_y, {});
    m_env_box.assign(m_droplets.size(), { 0, 0, -1, -1 });
    if (m_settings.trace_all) {
        std::fill(mask.begin(), mask.end(), uint8_t(k_fp_camera | k_fp_shadow | k_fp_env));
        for (auto& t : m_tile_casters)
            for (size_t j = 0; j < m_droplets.size(); ++j)
                t.push_back(int(j));
    }
    auto pixel_box = [&](double x0, double y0, double x1, double y1) {
        x0 = std::clamp(x0, -2.0, m_width + 2.0), x1 = std::clamp(x1, -2.0, m_width + 2.0);
        y0 = std::clamp(y0, -2.0, m_height + 2.0), y1 = std::clamp(y1, -2.0, m_height + 2.0);
        return std::array<int, 4> { std::max(0, int(std::floor(x0))),
            std::max(0, int(std::floor(y0))), std::min(m_width - 1, int(std::ceil(x1))),
            std::min(m_height - 1, int(std::ceil(y1))) };
    };
    auto fill = [&](const std::array<int, 4>& b, uint8_t flag) {
        for (int y = b[1]; y <= b[3]; ++y)
            for (int x = b[0]; x <= b[2]; ++x)
                mask[size_t(y) * m_width + x] |= flag;
    };
    // The box of each droplet's shadow on the proxy, from a subsample of its
    // vertices (one proxy ray each, away from the sun), droplets in parallel.
    std::vector<std::array<double, 4>> shadow_boxes(
        m_droplets.size(), { 1e30, 1e30, -1e30, -1e30 });
    tbb::parallel_for(size_t(0), m_droplets.size(), [&](size_t j) {
        const DropletGeometry& d = m_droplets[j];
        if (d.behind || !(m_settings.shadows || m_settings.caustics))
            return;
        std::array<double, 4>& b = shadow_boxes[j];
        const size_t step = std::max<size_t>(1, d.vertex_count / 2048);
        for (size_t i = 0; i < d.vertex_count; i += step) {
            const V3f p = load3(&d.positions[3 * i]);
            double sx, sy;
            if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
                continue;
            const Hit h = intersect(m_scene_proxy, p, -m_sundir);
            if (h.valid) {
                const V3f q = p - h.t * m_sundir;
                if (m_camera.project(Imath::V3d(q.x, q.y, q.z), sx, sy))
                    b = { std::min(b[0], sx), std::min(b[1], sy), std::max(b[2], sx),
                        std::max(b[3], sy) };
            }
        }
    });
    for (const DropletGeometry& d : m_droplets) {
        const int j = int(&d - m_droplets.data());
        // The droplet's screen box (from add_droplets) and its shadow's.
        const double x0 = d.screen_x0, y0 = d.screen_y0, x1 = d.screen_x1, y1 = d.screen_y1;
        const bool behind = d.behind;
        const double sx0 = shadow_boxes[j][0], sy0 = shadow_boxes[j][1], sx1 = shadow_boxes[j][2],
                     sy1 = shadow_boxes[j][3];
        auto add_to_tiles = [&](std::vector<std::vector<int>>& list, const std::array<int, 4>& b) {
            if (b[0] > b[2] || b[1] > b[3])
                return;
            for (int ty = b[1] / k_tile; ty <= b[3] / k_tile; ++ty)
                for (int tx = b[0] / k_tile; tx <= b[2] / k_tile; ++tx)
                    list[size_t(ty) * m_tiles_x + tx].push_back(j);
        };
        if (behind) {
            // Around the camera: anything may change anywhere.
            m_env_box[j] = { 0, 0, m_width - 1, m_height - 1 };
            fill(m_env_box[j], k_fp_camera | k_fp_shadow | k_fp_env);
            for (auto& t : tiles)
                t.push_back(j);
            add_to_tiles(m_tile_casters, m_env_box[j]);
            continue;
        }
        if (x1 >= x0) {
            // 3 px: the pixel footprint of a jittered sample plus rounding.
            const std::array<int, 4> screen = pixel_box(x0 - 3, y0 - 3, x1 + 3, y1 + 3);
            fill(screen, k_fp_camera | k_fp_shadow);
            add_to_tiles(m_tile_casters, screen);
            const double grow = m_settings.margin * std::max(x1 - x0, y1 - y0) + 2.0;
            m_env_box[j] = pixel_box(x0 - grow, y0 - grow, x1 + grow, y1 + grow);
            fill(m_env_box[j], k_fp_env);
            add_to_tiles(tiles, m_env_box[j]);
        }
        if (sx1 >= sx0) {
            const double grow = 0.25 * std::max(sx1 - sx0, sy1 - sy0) + 3.0;
            const std::array<int, 4> shadow_box
                = pixel_box(sx0 - grow, sy0 - grow, sx1 + grow, sy1 + grow);
            fill(shadow_box, k_fp_shadow);
            add_to_tiles(m_tile_casters, shadow_box);
        }
    }
    // Every pixel a caustic photon reached.
    for (size_t i = 0; i < mask.size(); ++i)
        if (m_pix_caustic[i] != V3f(0))
            mask[i] |= k_fp_caustic;
}

} // namespace dfx::render
