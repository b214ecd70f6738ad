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

// --- Photons (caustics) ------------------------------------------------------------

struct PhotonTask {
    int droplet;
    int stratum_count; // k: the droplet's emitter is a k×k grid of strata
    int first, count; // photon indices [first, first + count)
};

struct Deposit {
    float x, y;
    V3f power;
    bool wet; // on the leaf under water
};

struct TaskResult {
    std::vector<Deposit> deposits;
    double entering[3] = { 0, 0, 0 }, deposited[3] = { 0, 0, 0 }, escaped[3] = { 0, 0, 0 },
           lost[3] = { 0, 0, 0 };
};

void
add3(double acc[3], const V3f& v)
{
    for (int c = 0; c < 3; ++c)
        acc[c] += v[c];
}

// The emitters: the disc of radius R perpendicular to the sun that shadows
// each droplet's bounding sphere, photons on a stratified k×k grid mapped onto
// it. Each photon carries E_sun·πR²/k² and counts only if its first hit is
// that droplet, so every sun ray through a droplet is counted once.
class PhotonTracer {
public:
    explicit PhotonTracer(const Renderer& r)
        : R(r)
    {
        make_basis(R.m_sundir, e1, e2);
    }
    /// Strata per droplet and the tasks of up to 4096 photons each.
    void plan(std::vector<PhotonTask>& tasks, DropletRenderStats& stats);
    /// Photon i of droplet j's k×k emitter, followed to the leaf or away.
    void trace(int j, int k, int i, TaskResult& res) const;
    /// A task's figures into the stats, its deposits splatted onto the grids.
    void merge(const TaskResult& res, std::vector<float> (&power_grid)[2],
        DropletRenderStats& stats) const;

private:
    const Renderer& R;
    V3f e1, e2;
    std::vector<float> radius;
    std::vector<V3f> centre;
};

void
PhotonTracer::plan(std::vector<PhotonTask>& tasks, DropletRenderStats& stats)
{
    const size_t n = R.m_droplets.size();
    radius.resize(n);
    centre.resize(n);
    const V3f axis = R.camera_axis();
    for (size_t j = 0; j < n; ++j) {
        centre[j] = R.m_sphere_centre[j];
        radius[j] = R.m_sphere_radius[j] * 1.01f + 1e-6f;
        const float depth = std::max(1e-4f, centre[j].dot(axis));
        const double side_pixels = 2.0 * radius[j] / R.m_camera.pixel_footprint(depth);
        double wanted = R.m_settings.photons * R.m_sample_scale * 0.25 * k_pi_f * side_pixels
            * side_pixels; // photons per pixel on the disc's area
        wanted = std::clamp(
            wanted, 256.0, std::max(256.0, R.m_settings.max_photons * R.m_sample_scale));
        const int k = int(std::ceil(std::sqrt(wanted)));
        const int total = k * k;
        for (int first = 0; first < total; first += 4096)
            tasks.push_back({ int(j), k, first, std::min(4096, total - first) });
        stats.photons_emitted += size_t(total);
    }
}

void
PhotonTracer::trace(int j, int k, int i, TaskResult& res) const
{
    const DropletRenderSettings& st = R.m_settings;
    const float Rd = radius[j];
    const V3f photon_power = R.m_esun * (k_pi_f * Rd * Rd / float(k * k));
    Sampler rng { st.seed, 0x70686f746f6e0000ULL + uint64_t(j), uint64_t(i) };
    const float u1 = (float(i % k) + rng.next()) / float(k);
    const float u2 = (float(i / k) + rng.next()) / float(k);
    const V3f to_sun = sample_cone(R.m_sundir, R.m_sun_half_angle, rng.next(), rng.next());
    V3f power = photon_power;
    float ior = st.ior;
    if (st.dispersion) {
        static const float ior_rgb[3] = { 1.3315f, 1.3354f, 1.3396f };
        const int c = i % 3;
        ior = ior_rgb[c];
        power = V3f(0);
        power[c] = 3.0f * photon_power[c];
    }
    // The k×k strata mapped onto the disc of radius R (Shirley–Chiu concentric
    // map: area-preserving, strata stay compact).
    float dx = 2.0f * u1 - 1.0f, dy = 2.0f * u2 - 1.0f, r = 0, phi = 0;
    if (std::fabs(dx) > std::fabs(dy))
        r = dx, phi = 0.25f * k_pi_f * (dy / dx);
    else if (dy != 0.0f)
        r = dy, phi = 0.5f * k_pi_f - 0.25f * k_pi_f * (dx / dy);
    V3f o = centre[j] + R.m_sundir * (2.0f * Rd) + (r * Rd * std::cos(phi)) * e1
        + (r * Rd * std::sin(phi)) * e2;
    V3f dir = -to_sun;
    int inside = 0;
    bool first = true, finished = false;
    for (int depth = 0; depth <= st.depth; ++depth) {
        // First segment: the droplets alone, then the proxy only up to the hit
        // (it may shade a droplet hanging below it); in water only droplets
        // can be next (bases lie on the proxy).
        const Hit h = R.intersect(first || inside > 0 ? R.m_scene_drops : R.m_scene_all, o, dir);
        if (first) {
            if (!h.valid || h.geom != unsigned(1 + j))
                return; // direct sun, or another emitter's photon
            if (R.occluded(R.m_scene_proxy, o, dir, h.t))
                return; // the proxy shades this droplet
            add3(res.entering, power);
            first = false;
        }
        if (!h.valid) {
            add3(res.escaped, power);
            finished = true;
            break;
        }
        const bool is_proxy = h.geom == k_proxy_geom;
        // On the proxy only the point matters (it is projected to a pixel):
        // o + t·d, without the proxy mesh's memory.
        V3f p = o + h.t * dir, ng(0, 1, 0), ns(0, 1, 0);
        if (!is_proxy)
            R.surface(h, p, ng, ns);
        const bool entering = !is_proxy && dir.dot(ng) < 0.0f;
        const bool is_base = !is_proxy && R.m_droplets[h.geom - 1].is_base[h.prim];
        if (!is_proxy && !entering && inside == 0)
            inside = 1;
        if (is_proxy || (inside > 0 && is_base)) {
            double sx, sy;
            add3(res.deposited, power);
            const bool on_image = R.m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy);
            if (on_image)
                res.deposits.push_back({ float(sx), float(sy), power, inside > 0 });
            finished = true;
            break;
        }
        if ((entering && inside > 0) || (!entering && inside > 1)) {
            inside += entering ? 1 : -1;
            o = offset_ray_origin(p, entering ? -ng : ng);
            continue;
        }
        const float eta_i = entering ? 1.0f : ior, eta_t = entering ? ior : 1.0f;
        const V3f ng_in = entering ? ng : -ng;
        V3f n = ns;
        if (n.dot(ng_in) < 0.0f)
            n = -n;
        const float Rf = fresnel_dielectric(std::max(0.0f, -dir.dot(n)), eta_i, eta_t);
        V3f t(0.0f);
        // Russian roulette on Fresnel: power is kept, the choice is random.
        const bool can_refract = refract(dir, n, eta_i / eta_t, t) && t.dot(ng_in) < 0.0f;
        if (rng.next() < Rf || !can_refract) {
            V3f rr = reflect(dir, n);
            if (rr.dot(ng_in) <= 0.0f)
                rr = reflect(dir, ng_in);
            dir = rr;
            o = offset_ray_origin(p, ng_in);
        } else {
            dir = t;
            o = offset_ray_origin(p, -ng_in);
            inside += entering ? 1 : -1;
        }
    }
    if (!finished)
        add3(res.lost, power);
}

void
PhotonTracer::merge(
    const TaskResult& res, std::vector<float> (&power_grid)[2], DropletRenderStats& stats) const
{
    for (int c = 0; c < 3; ++c) {
        stats.photon_power_entering[c] += res.entering[c];
        stats.photon_power_deposited[c] += res.deposited[c];
        stats.photon_power_escaped[c] += res.escaped[c];
        stats.photon_power_lost[c] += res.lost[c];
    }
    const int W = R.m_width, H = R.m_height;
    for (const Deposit& dep : res.deposits) {
        // Bilinear splat of power onto pixel centres: conserves power.
        const float fx = dep.x - 0.5f, fy = dep.y - 0.5f;
        const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
        const float wx = fx - x0, wy = fy - y0;
        for (int dy = 0; dy < 2; ++dy)
            for (int dx = 0; dx < 2; ++dx) {
                const int x = std::clamp(x0 + dx, 0, W - 1), y = std::clamp(y0 + dy, 0, H - 1);
                const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
                float* g = &power_grid[dep.wet][3 * (size_t(y) * W + x)];
                for (int c = 0; c < 3; ++c)
                    g[c] += w * dep.power[c];
            }
    }
}

V3f
Renderer::camera_axis() const
{
    return V3f(float(m_camera.world_from_camera[0][2]), float(m_camera.world_from_camera[1][2]),
               float(m_camera.world_from_camera[2][2]))
        * -1.0f; // camera −Z in world
}

void
Renderer::photon_pass(DropletRenderStats& stats, const ProgressFn& progress)
{
    if (!m_settings.caustics || m_esun == V3f(0))
        return;
    PhotonTracer tracer(*this);
    std::vector<PhotonTask> tasks;
    tracer.plan(tasks, stats);
    std::vector<float> power_grid[2]; // deposits on the leaf in air [0], under water [1]
    for (auto& g : power_grid)
        g.assign(size_t(m_width) * m_height * 3, 0.0f);
    const size_t chunk = 256;
    std::vector<TaskResult> results;
    for (size_t start = 0; start < tasks.size(); start += chunk) {
        const size_t end = std::min(tasks.size(), start + chunk);
        results.assign(end - start, TaskResult());
        tbb::parallel_for(tbb::blocked_range<size_t>(start, end, 1), [&](const auto& range) {
            for (size_t ti = range.begin(); ti != range.end(); ++ti) {
                const PhotonTask& task = tasks[ti];
                for (int i = task.first; i < task.first + task.count; ++i)
                    tracer.trace(task.droplet, task.stratum_count, i, results[ti - start]);
            }
        });
        // Merge in task order: deterministic for any thread count.
        for (const TaskResult& res : results)
            tracer.merge(res, power_grid, stats);
        if (progress)
            progress(0.3 * double(end) / double(tasks.size()));
    }
    caustic_estimate(power_grid, stats);
}

namespace {

// Separable Gaussian (normalised `kernel`) of a C-channel W×H grid, zero
// outside the image.
void
blur_zero_outside(std::vector<float>& grid, int C, int W, int H, const std::vector<float>& kernel)
{
    const int radius_px = int(kernel.size() / 2);
    if (radius_px == 0)
        return;
    std::vector<float> tmp(grid.size(), 0.0f);
    for (int horizontal = 1; horizontal >= 0; --horizontal) {
        const std::vector<float>& src = horizontal ? grid : tmp;
        std::vector<float>& dst = horizontal ? tmp : grid;
        tbb::parallel_for(0, H, [&](int y) {
            for (int x = 0; x < W; ++x) {
                float acc[3] = { 0, 0, 0 };
                for (int i = -radius_px; i <= radius_px; ++i) {
                    const int sx = horizontal ? x + i : x, sy = horizontal ? y : y + i;
                    if (sx < 0 || sy < 0 || sx >= W || sy >= H)
                        continue;
                    const float* s = &src[C * (size_t(sy) * W + sx)];
                    const float w = kernel[i + radius_px];
                    for (int c = 0; c < C; ++c)
                        acc[c] += w * s[c];
                }
                float* o = &dst[C * (size_t(y) * W + x)];
                for (int c = 0; c < C; ++c)
                    o[c] = acc[c];
            }
        });
    }
}

} // namespace

void
Renderer::caustic_estimate(std::vector<float> (&power_grid)[2], DropletRenderStats& stats)
{
    // Density estimate, one per region — the leaf under water (wet) and in
    // air (dry) — so that the Gaussian (σ = caustic_radius px) never carries
    // power across a contact line: the bright focus under a droplet stays
    // under it and the direct sun outside gets none of it. Each deposit's
    // kernel is normalised over the covered pixels of its region,
    // E = mask ⊙ G∗(P ⊘ G∗mask), which keeps every photon's power (also at the
    // image border and the proxy's silhouette); then divide by the proxy area
    // each pixel sees.
    const size_t npix = size_t(m_width) * m_height;
    const float sigma = std::max(0.0f, m_settings.caustic_radius);
    const int radius_px = sigma > 0.0f ? std::max(1, int(std::ceil(3.0f * sigma))) : 0;
    std::vector<float> kernel(2 * radius_px + 1, 1.0f);
    if (sigma > 0.0f) {
        float ksum = 0;
        for (int i = -radius_px; i <= radius_px; ++i)
            ksum += kernel[i + radius_px] = std::exp(-0.5f * i * i / (sigma * sigma));
        for (float& v : kernel)
            v /= ksum;
    }
    std::vector<float> estimate[2];
    for (int wet = 1; wet >= 0; --wet) { // wet first: what it cannot place goes dry
        std::vector<float> weight(npix, 0.0f); // G∗mask
        for (size_t i = 0; i < npix; ++i)
            weight[i] = m_pix_a[i] > 0.0f && bool(m_pix_wet[i]) == bool(wet) ? 1.0f : 0.0f;
        const std::vector<float> region = weight;
        blur_zero_outside(weight, 1, m_width, m_height, kernel);
        std::vector<float>& grid = power_grid[wet];
        for (size_t i = 0; i < npix; ++i) {
            float* g = &grid[3 * i];
            if (g[0] == 0.0f && g[1] == 0.0f && g[2] == 0.0f)
                continue;
            if (weight[i] > 1e-6f) {
                for (int c = 0; c < 3; ++c)
                    g[c] /= weight[i];
            } else if (wet) {
                // A wet deposit with no wet pixel within reach (the wet mask
                // missed it): it joins the dry estimate rather than vanish.
                float* d = &power_grid[0][3 * i];
                for (int c = 0; c < 3; ++c)
                    d[c] += g[c], g[c] = 0.0f;
            } else {
                for (int c = 0; c < 3; ++c)
                    g[c] = 0.0f; // nowhere to go: off the proxy, far from it
            }
        }
        blur_zero_outside(grid, 3, m_width, m_height, kernel);
        for (size_t i = 0; i < npix; ++i)
            for (int c = 0; c < 3; ++c)
                grid[3 * i + c] *= region[i];
        estimate[wet] = std::move(grid);
    }
    const V3f axis_c = camera_axis();
    for (int y = 0; y < m_height; ++y)
        for (int x = 0; x < m_width; ++x) {
            const size_t i = size_t(y) * m_width + x;
            const float* g = &estimate[m_pix_wet[i] ? 1 : 0][3 * i];
            if (m_pix_a[i] <= 0.0f || (g[0] == 0.0f && g[1] == 0.0f && g[2] == 0.0f))
                continue;
            // Proxy area seen by the pixel: A = r²·cos³α / (f²·|n·v|).
            const V3f P = m_pix_p[i];
            const float r = P.length();
            if (r <= 0.0f)
                continue;
            const V3f v = P / r;
            const float cos_alpha = std::max(1e-3f, v.dot(axis_c));
            const float cos_n = std::max(0.05f, std::fabs(m_pix_n[i].dot(v)));
            const float f = float(m_camera.focal_pixels);
            const float area = r * r * cos_alpha * cos_alpha * cos_alpha / (f * f * cos_n);
            m_pix_caustic[i] = V3f(g[0], g[1], g[2]) / area;
            for (int c = 0; c < 3; ++c)
                stats.caustic_power_in_grid[c] += double(g[c]);
        }
}

} // namespace dfx::render
