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

void
Renderer::camera_pass(DropletRenderResult& out, const ImageBuf& photo, const ProgressFn& progress)
{
    const int W = m_width, H = m_height;
    const size_t n = size_t(W) * H;
    const ImageSpec& ps = photo.spec();
    const int nch = ps.nchannels;
    std::vector<float> photo_px(n * nch);
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, photo_px.data());

    // I_naug everywhere: the proxy shading without droplets (photo off the proxy).
    std::vector<float> naug(photo_px), aug;
    std::vector<V3f> e_env(n, V3f(0));
    std::vector<float> n_dot_l(n, 0), n_dot_h(n, 0);
    // Rows in parallel; the relative-error sums per row, added in row order.
    std::vector<double> row_num(size_t(H), 0.0), row_den(size_t(H), 0.0);
    tbb::parallel_for(0, H, [&](int y) {
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            if (m_pix_a[i] <= 0.0f)
                continue;
            const V3f nn = m_pix_n[i];
            const Imath::V3d centre_dir = m_camera.ray_direction(x + 0.5, y + 0.5);
            const V3f to_viewer(-float(centre_dir.x), -float(centre_dir.y), -float(centre_dir.z));
            e_env[i] = sky_irradiance(nn);
            n_dot_l[i] = std::max(0.0f, nn.dot(m_sundir));
            n_dot_h[i] = specular_pow(m_pix_k[i], nn, to_viewer);
            const V3f L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i], m_esun,
                                      1.0f, V3f(0), e_env[i], V3f(0));
            for (int c = 0; c < 3; ++c) {
                naug[i * nch + c] = L[c];
                if (m_pix_a[i] >= 0.999f) {
                    row_num[size_t(y)] += std::fabs(double(L[c]) - photo_px[i * nch + c]);
                    row_den[size_t(y)] += std::fabs(double(photo_px[i * nch + c]));
                }
            }
        }
    });
    double rel_num = 0, rel_den = 0;
    for (int y = 0; y < H; ++y)
        rel_num += row_num[size_t(y)], rel_den += row_den[size_t(y)];
    out.stats.naug_mean_relative_error = rel_den > 0 ? rel_num / rel_den : 0.0;
    aug = naug;

    m_tiles_x = (W + k_tile - 1) / k_tile;
    m_tiles_y = (H + k_tile - 1) / k_tile;
    std::vector<uint8_t> mask;
    footprint(mask);
    size_t traced = 0;
    for (uint8_t m : mask) {
        traced += m != 0;
        out.stats.camera_region_pixels += (m & k_fp_camera) != 0;
        out.stats.shadow_region_pixels += (m & (k_fp_camera | k_fp_shadow)) != 0;
    }
    out.stats.traced_pixels = traced;
    out.stats.traced_fraction = double(traced) / double(n);

    std::vector<float> coverage(n, 0.0f), shadow(n, 0.0f);
    std::vector<V3f> droplet_rgb(n, V3f(0)), caustic_rad(n, V3f(0));
    const int sx = std::max(1, int(std::lround(std::sqrt(double(std::max(1, m_settings.spp))))));
    const int sy = (std::max(1, m_settings.spp) + sx - 1) / sx;
    const int spp = sx * sy;
    std::atomic<size_t> rows_done { 0 }, rays { 0 };

    // ΔE_env is smooth away from the droplets: it is sampled on a grid of
    // nodes every `env_step` pixels and interpolated bilinearly, except where
    // a node is missing (off the proxy) or the pixel is within 1.25 bounding
    // radii of a droplet (steep there), which are computed at the pixel.
    const int g = std::max(1, m_settings.env_step);
    constexpr float k_near = 1.25f;  // bounding radii
    const int gnx = (W - 1) / g + 1, gny = (H - 1) / g + 1;
    std::vector<V3f> node_delta(size_t(gnx) * gny, V3f(0));
    std::vector<uint8_t> node_ok(size_t(gnx) * gny, 0);
    auto near_droplet = [&](const V3f& p, int px, int py) {
        const int tx = std::clamp(px / k_tile, 0, m_tiles_x - 1),
                  ty = std::clamp(py / k_tile, 0, m_tiles_y - 1);
        for (int j : m_tile_droplets[size_t(ty) * m_tiles_x + tx])
            if ((m_sphere_centre[j] - p).length2()
                < k_near * k_near * m_sphere_radius[j] * m_sphere_radius[j])
                return true;
        return false;
    };
    auto pixel_delta = [&](size_t i, int x, int y) {
        Sampler env_rng { m_settings.seed, uint64_t(i), 0x656e76ULL << 32 };
        return env_delta(m_pix_p[i], m_pix_n[i], x, y, env_rng);
    };
    const bool use_grid = g > 1 && m_settings.env_occlusion;
    const auto grid_t0 = std::chrono::steady_clock::now();
    const size_t grid_r0 = rays_cast();
    if (use_grid) {
        tbb::parallel_for(tbb::blocked_range<int>(0, gny, 1), [&](const tbb::blocked_range<int>& r) {
            for (int gy = r.begin(); gy != r.end(); ++gy)
                for (int gx = 0; gx < gnx; ++gx) {
                    const int x = gx * g, y = gy * g;
                    const size_t i = size_t(y) * W + x;
                    const size_t k = size_t(gy) * gnx + gx;
                    if (m_pix_a[i] <= 0.0f || near_droplet(m_pix_p[i], x, y))
                        continue;
                    node_ok[k] = 1;
                    if (mask[i] & k_fp_env)
                        node_delta[k] = pixel_delta(i, x, y);
                }
        });
    }
    out.stats.sky_grid_seconds
        = std::chrono::duration<double>(std::chrono::steady_clock::now() - grid_t0).count();
    out.stats.sky_grid_rays = rays_cast() - grid_r0;
    auto sky_delta = [&](size_t i, int x, int y) -> V3f {
        if (!(mask[i] & k_fp_env) || !m_settings.env_occlusion)
            return V3f(0);
        if (!use_grid)
            return pixel_delta(i, x, y);
        const int gx = x / g, gy = y / g;
        if (x % g == 0 && y % g == 0 && node_ok[size_t(gy) * gnx + gx])
            return node_delta[size_t(gy) * gnx + gx];
        if (gx + 1 < gnx && gy + 1 < gny && !near_droplet(m_pix_p[i], x, y)) {
            const size_t k00 = size_t(gy) * gnx + gx, k10 = k00 + 1, k01 = k00 + gnx,
                         k11 = k01 + 1;
            if (node_ok[k00] && node_ok[k10] && node_ok[k01] && node_ok[k11]) {
                const float fx = float(x - gx * g) / g, fy = float(y - gy * g) / g;
                return (1 - fy) * ((1 - fx) * node_delta[k00] + fx * node_delta[k10])
                       + fy * ((1 - fx) * node_delta[k01] + fx * node_delta[k11]);
            }
        }
        return pixel_delta(i, x, y);
    };

    // Adaptive sampling: the first pass takes stratum (0, 0) of every 2×2 block
    // of strata; the rest follow only where the first pass disagrees.
    std::vector<int> first_pass, rest_pass;
    const bool adaptive = m_settings.adaptive > 0 && sx >= 2 && sy >= 2;
    for (int s = 0; s < spp; ++s)
        ((s % sx) % 2 == 0 && (s / sx) % 2 == 0 ? first_pass : rest_pass).push_back(s);
    if (first_pass.size() > 64)
        first_pass.resize(0);  // beyond 64 first-pass samples: plain sampling

    // Conservative per-pixel test before any shadow ray: can a ray towards the
    // sun disc from anywhere in this pixel's footprint pass within a droplet's
    // bounding sphere? If not, every sample is lit and no ray is needed.
    const float pixel_angle = float(1.5 / std::max(1e-9, m_camera.focal_pixels));
    const float sin_half = std::sin(m_sun_half_angle);
    auto may_be_shadowed = [&](const V3f& p, int x, int y) {
        if (!m_settings.shadows)
            return false;
        const int tx = std::clamp(x / k_tile, 0, m_tiles_x - 1),
                  ty = std::clamp(y / k_tile, 0, m_tiles_y - 1);
        const float slack = pixel_angle * p.length() * 4.0f;  // footprint of q, generous
        for (int j : m_tile_casters[size_t(ty) * m_tiles_x + tx]) {
            const V3f to_c = m_sphere_centre[j] - p;
            const float R = m_sphere_radius[j];
            const float t = to_c.dot(m_sundir);
            if (t < -(R + slack))
                continue;  // behind the point, away from the sun
            const float dist2 = std::max(0.0f, to_c.length2() - t * t);
            const float reach = R + slack + std::max(0.0f, t) * sin_half * 1.01f;
            if (dist2 <= reach * reach)
                return true;
        }
        return false;
    };

    tbb::parallel_for(tbb::blocked_range<int>(0, H, 1), [&](const tbb::blocked_range<int>& range) {
        for (int y = range.begin(); y != range.end(); ++y) {
            size_t row_rays = 0;
            for (int x = 0; x < W; ++x) {
                const size_t i = size_t(y) * W + x;
                const uint8_t flags = mask[i];
                const bool on_proxy = m_pix_a[i] > 0.0f;
                if (!flags || (!on_proxy && !(flags & k_fp_camera)))
                    continue;
                const V3f base(load3(&naug[i * nch]));
                double diff[3] = { 0, 0, 0 }, drop[3] = { 0, 0, 0 };
                double hits = 0, blocked = 0;
                // ΔE_env once per pixel (it is smooth), shared by all samples.
                // Evaluated when a sample first sees the proxy directly (never
                // for pixels whose samples all meet a droplet); its own random
                // stream, so the value does not depend on when.
                bool delta_done = false;
                V3f delta_value(0);
                auto delta = [&]() -> const V3f& {
                    if (!delta_done && on_proxy)
                        delta_value = sky_delta(i, x, y);
                    delta_done = true;
                    return delta_value;
                };
                const V3f nn = m_pix_n[i], pp = m_pix_p[i];
                // E_c where the camera sees the proxy directly: this pixel's,
                // but at a pixel whose centre lies under a droplet's contact
                // line the sample sees the leaf just outside it, in air.
                auto direct_caustic = [&](const V3f& q) {
                    return m_pix_wet[i] ? caustic_at(q, false) : m_pix_caustic[i];
                };
                const uint64_t pixel_shift = mix64(uint64_t(i) ^ (uint64_t(m_settings.seed) << 40));
                const bool camera_rays = flags & k_fp_camera;
                const bool shadow_rays
                    = (flags & (k_fp_camera | k_fp_shadow)) && may_be_shadowed(pp, x, y);
                if (!camera_rays && !shadow_rays) {
                    // No ray can change here but the sky or a caustic: every
                    // sample would give the same value.
                    const V3f L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i],
                                              m_esun, 1.0f, direct_caustic(pp), e_env[i], delta());
                    for (int c = 0; c < 3; ++c)
                        diff[c] = spp * (double(L[c]) - double(base[c]));
                }
                // One camera sample: where it meets the proxy is on the pixel's
                // tangent plane (the PROXY image is the camera's first proxy
                // hit), so the camera ray is tested against the droplets alone.
                struct SampleResult {
                    float hit = 0;          // 1: the sample met a droplet
                    bool near_sun = false;  // a path escaped near the sun disc
                    V3f L { 0 };            // its radiance (the I_naug value where nothing changes)
                    V3f L_drop { 0 };       // the droplet part: L × hit
                    float blocked = 0;      // sun blocked on the proxy part
                    float vis = 1;          // sun visibility of a proxy sample
                };
                const bool edge = m_pix_a[i] < 1.0f;
                auto proxy_point = [&](const V3f& dir, V3f& q, float& t_proxy) {
                    q = pp;
                    t_proxy = k_inf;
                    if (!on_proxy)
                        return;
                    const float dn = dir.dot(nn);
                    const float t = dn != 0.0f ? pp.dot(nn) / dn : -1.0f;
                    const V3f qt = t * dir;
                    if (t > 0.0f && (qt - pp).length() < m_plane_tolerance * pp.length())
                        q = qt, t_proxy = t;
                    else
                        t_proxy = pp.length2() / std::max(1e-20f, dir.dot(pp));
                };
                auto camera_hit = [&](const V3f& dir, V3f& q, float t_proxy) {
                    // Partly covered pixels: some samples miss the proxy and
                    // may see a droplet behind its silhouette.
                    Hit h = edge ? intersect(m_scene_all, V3f(0), dir)
                                 : intersect(m_scene_drops, V3f(0), dir, t_proxy * 1.001f);
                    ++row_rays;
                    if (edge && h.valid && h.geom == k_proxy_geom) {
                        V3f ng, ns;
                        surface(h, q, ng, ns);
                        h.valid = false;
                    }
                    return h;
                };
                // One camera sample s of a gsx × gsy grid of strata.
                auto run_sample = [&](int s, int gsx, int gsy) {
                    SampleResult r;
                    r.L = base;
                    Sampler rng { m_settings.seed, uint64_t(i), uint64_t(s) };
                    // The sample's sky-under-water direction stratum: another
                    // permutation of the strata than its image position's.
                    const uint64_t n_strata = uint64_t(gsx) * gsy;
                    rng.stratum = int((uint64_t(s) * coprime_step(n_strata) + pixel_shift) % n_strata);
                    rng.strata_x = gsx, rng.strata_y = gsy;
                    const float ux = rng.next(), uy = rng.next();
                    const float jx = (float(s % gsx) + ux) / float(gsx);
                    const float jy = (float(s / gsx) + uy) / float(gsy);
                    const Imath::V3d dd = m_camera.ray_direction(x + jx, y + jy);
                    const V3f dir(float(dd.x), float(dd.y), float(dd.z));
                    V3f q;
                    float t_proxy;
                    proxy_point(dir, q, t_proxy);
                    const Hit h = camera_rays ? camera_hit(dir, q, t_proxy) : Hit();
                    if (h.valid) {
                        // The footprint of one stratum: the ray to the next
                        // stratum across (1/gsx) and down (1/gsy).
                        PathRay ray { V3f(0), dir, {} };
                        const Imath::V3d ddx = m_camera.ray_direction(x + jx + 1.0 / gsx, y + jy);
                        const Imath::V3d ddy = m_camera.ray_direction(x + jx, y + jy + 1.0 / gsy);
                        ray.fp.valid = true;
                        ray.fp.dddx = V3f(float(ddx.x), float(ddx.y), float(ddx.z)) - dir;
                        ray.fp.dddy = V3f(float(ddy.x), float(ddy.y), float(ddy.z)) - dir;
                        ray.fp.centre_x = 0.5f - ux, ray.fp.centre_y = 0.5f - uy;
                        r.L = m_settings.dispersion
                                  ? trace_dispersive(ray, PathKind::Camera, rng, &h)
                                  : trace(ray, m_settings.ior, 0, 1.0f, 0, PathKind::Camera, rng,
                                          &h);
                        r.hit = 1;
                        r.L_drop = r.L;
                        r.near_sun = rng.near_sun;
                        return r;
                    }
                    if (!on_proxy)
                        return r;  // not our surface: the photo stays (I_naug)
                    // The proxy seen directly: the pixel's own albedo and normal,
                    // visibility from where this sample meets the proxy.
                    r.vis = shadow_rays ? sun_visibility(q, nn, rng) : 1.0f;
                    r.blocked = 1.0f - r.vis;
                    r.L = shade_proxy(m_pix_albedo[i], m_pix_k[i], n_dot_l[i], n_dot_h[i], m_esun,
                                      r.vis, direct_caustic(q), e_env[i], delta());
                    return r;
                };
                int used = spp;
                auto accumulate = [&](const SampleResult& r) {
                    hits += r.hit;
                    blocked += r.blocked;
                    for (int c = 0; c < 3; ++c) {
                        diff[c] += double(r.L[c]) - double(base[c]);
                        drop[c] += r.L_drop[c];
                    }
                };
                if (camera_rays || shadow_rays) {
                    // Adaptive: a first pass of one sample per 2×2 strata block;
                    // if they agree — all on droplets with radiance within
                    // `adaptive` of each other, or all on the proxy with the same
                    // sun visibility — and the pixel's four corners agree too
                    // (no silhouette or shadow edge crosses the pixel), the
                    // first pass is the pixel. Otherwise every sample is taken.
                    const int n_first = adaptive ? int(first_pass.size()) : 0;
                    if (n_first == 0 || edge) {
                        for (int s = 0; s < spp; ++s)
                            accumulate(run_sample(s, sx, sy));
                    } else {
                        std::array<SampleResult, 64> first;
                        int nh = 0, nlit = 0;
                        bool near_sun = false;
                        V3f lo(k_inf), hi(-k_inf), sum(0);
                        for (int k = 0; k < n_first; ++k) {
                            first[k] = run_sample(first_pass[k], sx, sy);
                            nh += first[k].hit > 0.5f;
                            nlit += first[k].vis > 0.5f;
                            near_sun = near_sun || first[k].near_sun;
                            for (int c = 0; c < 3; ++c) {
                                lo[c] = std::min(lo[c], first[k].L[c]);
                                hi[c] = std::max(hi[c], first[k].L[c]);
                            }
                            sum += first[k].L;
                        }
                        // A first-pass sample stands for a 2×2 block of strata:
                        // if its doubled footprint came near the sun disc, a glint
                        // may lie in the strata it did not take.
                        bool agree = false;
                        if (near_sun) {
                            agree = false;
                        } else if (nh == n_first) {
                            const V3f mean = sum / float(n_first);
                            const float scale = std::max(
                                { mean.x, mean.y, mean.z, base.x, base.y, base.z, 1e-6f });
                            agree = std::max({ hi.x - lo.x, hi.y - lo.y, hi.z - lo.z })
                                    <= m_settings.adaptive * scale;
                        } else if (nh == 0) {
                            agree = !on_proxy || nlit == 0 || nlit == n_first;
                        }
                        // The corners: a droplet silhouette or a shadow edge
                        // inside the pixel shows as a disagreement there.
                        for (int k = 0; agree && k < 4; ++k) {
                            const Imath::V3d dd = m_camera.ray_direction(x + (k & 1), y + (k >> 1));
                            const V3f dir(float(dd.x), float(dd.y), float(dd.z));
                            V3f q;
                            float t_proxy;
                            proxy_point(dir, q, t_proxy);
                            const bool hit = camera_rays && camera_hit(dir, q, t_proxy).valid;
                            if (hit != (nh == n_first)) {
                                agree = false;
                                break;
                            }
                            if (!hit && on_proxy && shadow_rays) {
                                Sampler crng { m_settings.seed, uint64_t(i), uint64_t(spp + k) };
                                const float v = sun_visibility(q, nn, crng);
                                agree = (v > 0.5f) == (nlit == n_first);
                            }
                        }
                        for (int k = 0; k < n_first; ++k)
                            accumulate(first[k]);
                        if (agree)
                            used = n_first;
                        else
                            for (int s : rest_pass)
                                accumulate(run_sample(s, sx, sy));
                    }
                }
                for (int c = 0; c < 3; ++c) {
                    float v = float(double(base[c]) + diff[c] / used);
                    if (!std::isfinite(v))
                        v = base[c];
                    aug[i * nch + c] = diff[c] == 0.0 ? base[c] : v;
                    droplet_rgb[i][c] = float(drop[c] / used);
                }
                coverage[i] = float(hits / used);
                shadow[i] = float(blocked / used);
                if (on_proxy)
                    caustic_rad[i] = cw_mul(m_pix_albedo[i], direct_caustic(pp)) * (1.0f / k_pi_f);
            }
            rays += row_rays;
            const size_t done = ++rows_done;
            if (progress && (done % 16 == 0 || done == size_t(H)))
                progress(0.3 + 0.7 * double(done) / double(H));
        }
    });
    out.stats.camera_rays = rays;

    // Images: I_aug / I_naug with the photo's channels, M, and the passes.
    ImageSpec spec(W, H, nch, OIIO::TypeFloat);
    spec.x = ps.x, spec.y = ps.y;
    spec.full_x = ps.full_x, spec.full_y = ps.full_y;
    spec.full_width = ps.full_width, spec.full_height = ps.full_height;
    spec.channelnames = ps.channelnames;
    spec.alpha_channel = ps.alpha_channel;
    out.I_aug.reset(spec);
    out.I_naug.reset(spec);
    out.I_aug.set_pixels(out.I_aug.roi(), OIIO::TypeFloat, aug.data());
    out.I_naug.set_pixels(out.I_naug.roi(), OIIO::TypeFloat, naug.data());
    ImageSpec mspec(W, H, 1, OIIO::TypeFloat);
    mspec.x = ps.x, mspec.y = ps.y;
    mspec.channelnames = { "A" };
    out.M.reset(mspec);
    out.M.set_pixels(out.M.roi(), OIIO::TypeFloat, coverage.data());
    ImageSpec pspec(W, H, 8, OIIO::TypeFloat);
    pspec.x = ps.x, pspec.y = ps.y;
    pspec.channelnames = { "droplets.R", "droplets.G", "droplets.B", "droplets.A",
                           "shadow.Y",   "caustic.R",  "caustic.G",  "caustic.B" };
    std::vector<float> passes(n * 8);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i) {
            float* p = &passes[8 * i];
            p[0] = droplet_rgb[i].x, p[1] = droplet_rgb[i].y, p[2] = droplet_rgb[i].z;
            p[3] = coverage[i];
            p[4] = shadow[i];
            p[5] = caustic_rad[i].x, p[6] = caustic_rad[i].y, p[7] = caustic_rad[i].z;
        }
    });
    out.passes.reset(pspec);
    out.passes.set_pixels(out.passes.roi(), OIIO::TypeFloat, passes.data());
}

}  // namespace dfx::render
