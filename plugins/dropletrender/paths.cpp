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

// --- Queries -------------------------------------------------------------------

Hit
Renderer::intersect(RTCScene scene, const V3f& org, const V3f& dir, float tfar) const
{
    ++ray_counter();
    return rt::intersect(scene, org, dir, tfar);
}

bool
Renderer::occluded(RTCScene scene, const V3f& org, const V3f& dir, float tfar) const
{
    ++ray_counter();
    return rt::occluded(scene, org, dir, tfar);
}

void
Renderer::surface(const Hit& h, V3f& p, V3f& ng, V3f& ns) const
{
    const float* pos;
    const float* nrm;
    const uint32_t* tri;
    if (h.geom == k_proxy_geom) {
        pos = m_proxy_positions.data();
        nrm = m_proxy_normals.data();
        tri = &m_proxy_indices[3 * size_t(h.prim)];
    } else {
        const DropletGeometry& d = m_droplets[h.geom - 1];
        pos = d.positions.data();
        nrm = d.normals.data();
        tri = &d.indices[3 * size_t(h.prim)];
    }
    const V3f p0 = load3(pos + 3 * tri[0]), p1 = load3(pos + 3 * tri[1]),
              p2 = load3(pos + 3 * tri[2]);
    const V3f n0 = load3(nrm + 3 * tri[0]), n1 = load3(nrm + 3 * tri[1]),
              n2 = load3(nrm + 3 * tri[2]);
    const float w = 1.0f - h.u - h.v;
    // Barycentric position is more accurate than org + t·dir (Wächter & Binder).
    p = w * p0 + h.u * p1 + h.v * p2;
    ng = (p1 - p0).cross(p2 - p0); // counter-clockwise seen from outside → outward
    const float len = ng.length();
    ng = len > 0 ? ng / len : V3f(0, 1, 0);
    ns = w * n0 + h.u * n1 + h.v * n2;
    const float ls = ns.length();
    ns = ls > 1e-12f ? ns / ls : ng;
}

// --- Shading -------------------------------------------------------------------

float
Renderer::sun_fraction(const PathRay& ray, Sampler& rng) const
{
    constexpr float rho_reach_scale = 2.0f;
    const V3f& l = m_sundir;
    if (!ray.fp.valid)
        return ray.dir.dot(l) >= m_sun_cos_half ? 1.0f : 0.0f;
    // In the plane perpendicular to the sun (small angles), the stratum is
    // the parallelogram c + α·a + β·b (α, β ∈ [−½, ½]) and the sun a disc of
    // radius ρ at the origin. The mean of the disc's indicator over the
    // parallelogram is |disc ∩ parallelogram| / |parallelogram|, estimated
    // deterministically with 8×8 points of the smaller shape. The strata of a
    // pixel tile its footprint, so a glint — the disc's image, often far
    // smaller than a pixel — gets its whole energy, spread over the pixels
    // its footprint covers, whatever the jitter: no lottery of which sample
    // hit the disc.
    const Footprint& fp = ray.fp;
    // Cheap rejection first: the stratum's centre lies within (|a| + |b|)/2
    // of the ray's direction and the far corner of its 2×2 block (the
    // adaptive test below) within 2(|a| + |b|).
    const float la = fp.dddx.length(), lb = fp.dddy.length();
    const float wide = std::min(3.0f, rho_reach_scale * (la + lb) + m_sun_half_angle);
    if (ray.dir.dot(l) < std::cos(wide))
        return 0.0f;
    const V3f centre = ray.dir + fp.centre_x * fp.dddx + fp.centre_y * fp.dddy;
    if (centre.dot(l) <= 0.0f)
        return 0.0f;
    V3f e1, e2;
    make_basis(l, e1, e2);
    const float cx = centre.dot(e1), cy = centre.dot(e2);
    const float ax = fp.dddx.dot(e1), ay = fp.dddx.dot(e2), bx = fp.dddy.dot(e1),
                by = fp.dddy.dot(e2);
    // A stratum whose directions span more than k_reliable_footprint: the
    // first-order picture has broken down (a grazing view of a rim, a
    // refraction at the critical angle) and the true directions curve far
    // from the parallelogram. The sun's image through such a path is
    // stretched thin and faint; it is left out rather than guessed (0.04 % of
    // the glint energy of the test scene).
    constexpr float k_reliable_footprint = 0.5f; // radians
    if (std::max(ax * ax + ay * ay, bx * bx + by * by)
        > k_reliable_footprint * k_reliable_footprint)
        return 0.0f;
    const float reach = 0.5f * (std::sqrt(ax * ax + ay * ay) + std::sqrt(bx * bx + by * by));
    const float dist = std::sqrt(cx * cx + cy * cy), rho = m_sun_half_angle;
    const float det = ax * by - ay * bx; // signed area of the parallelogram
    const float area = std::fabs(det), disc = k_pi_f * rho * rho;
    // Adaptive sampling: does the sun disc meet the 2×2 block of strata this
    // sample's stratum starts (a first-pass sample stands for it)? The block
    // is c_b + α·2a + β·2b, c_b = c + (a + b)/2; the disc meets it when its
    // centre lies within the block grown by ρ across each side.
    if (!rng.near_sun && area > 1e-14f) {
        const float bcx = cx + 0.5f * (ax + bx), bcy = cy + 0.5f * (ay + by);
        const float alpha = (-bcx * by + bcy * bx) / (2.0f * det),
                    beta = (-ax * bcy + ay * bcx) / (2.0f * det);
        const float grow_a = rho * std::sqrt(bx * bx + by * by) / (2.0f * area),
                    grow_b = rho * std::sqrt(ax * ax + ay * ay) / (2.0f * area);
        if (std::fabs(alpha) <= 0.5f + grow_a && std::fabs(beta) <= 0.5f + grow_b)
            rng.near_sun = true;
    } else if (dist <= rho + 2.0f * reach) {
        rng.near_sun = true;
    }
    if (dist > rho + reach)
        return 0.0f;
    if (!(area > 1e-14f))
        return dist <= rho ? 1.0f : 0.0f;
    constexpr int k_n = 8;
    int inside = 0;
    if (area >= disc) {
        // Points of the disc (equal-area rings × sectors) inside the parallelogram.
        for (int i = 0; i < k_n; ++i)
            for (int j = 0; j < k_n; ++j) {
                const float r = rho * std::sqrt((i + 0.5f) / k_n);
                const float phi = 2 * k_pi_f * (j + 0.5f) / k_n;
                const float qx = r * std::cos(phi) - cx, qy = r * std::sin(phi) - cy;
                const float alpha = (qx * by - qy * bx) / det, beta = (ax * qy - ay * qx) / det;
                inside += std::fabs(alpha) <= 0.5f && std::fabs(beta) <= 0.5f;
            }
        return float(inside) / (k_n * k_n) * disc / area;
    }
    // Points of the parallelogram inside the disc.
    for (int i = 0; i < k_n; ++i)
        for (int j = 0; j < k_n; ++j) {
            const float alpha = (i + 0.5f) / k_n - 0.5f, beta = (j + 0.5f) / k_n - 0.5f;
            const float px = cx + alpha * ax + beta * bx, py = cy + alpha * ay + beta * by;
            inside += px * px + py * py <= rho * rho;
        }
    return float(inside) / (k_n * k_n);
}

V3f
Renderer::escape_radiance(const PathRay& ray, PathKind kind, Sampler& rng) const
{
    if (kind == PathKind::Lighting)
        return sky_radiance(ray.dir, ray.fp.lighting_radius);
    const float radius = m_settings.env_filter ? ray.fp.cone_radius() : 0.0f;
    // Inside the frame the photo shows what lies that way, the sun too if it
    // is in the picture (README "Backplate"); the panorama and the sun's disc
    // beyond it.
    V3f photo(0);
    const float w
        = m_backplate.empty() ? 0.0f : m_backplate.lookup(m_camera, ray.dir, radius, photo);
    if (w >= 1.0f)
        return photo;
    V3f L = m_env.lookup(ray.dir, radius);
    if (m_settings.sun_glints && m_sun_half_angle > 0.0f)
        L += m_sun_radiance
            * sun_fraction(m_settings.env_filter ? ray : PathRay { ray.org, ray.dir, {} }, rng);
    return w > 0.0f ? w * photo + (1.0f - w) * L : L;
}

float
Renderer::specular_pow(float k, const V3f& n, const V3f& to_viewer) const
{
    if (k <= 0.0f)
        return 0.0f;
    const V3f h = (m_sundir + to_viewer).normalized();
    return std::pow(std::max(0.0f, n.dot(h)), m_alpha);
}

V3f
Renderer::caustic_at(const V3f& p, bool wet) const
{
    double sx, sy;
    if (!m_settings.caustics || !m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return V3f(0);
    const double fx = sx - 0.5, fy = sy - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f sum(0);
    float wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int x = x0 + dx, y = y0 + dy;
            if (x < 0 || y < 0 || x >= m_width || y >= m_height)
                continue;
            const size_t i = size_t(y) * m_width + x;
            if (m_pix_a[i] <= 0.0f || bool(m_pix_wet[i]) != wet)
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            sum += w * m_pix_caustic[i];
            wsum += w;
        }
    return wsum > 0 ? sum / wsum : V3f(0);
}

bool
Renderer::sky_wet_at(const V3f& p, V3f& e_sky) const
{
    // Bilinear between the map's nodes (every k_water_step pixels) around
    // the point, over those that are under water.
    double sx, sy;
    if (m_sky_wet.empty() || !m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return false;
    const double fx = (sx - 0.5) / k_water_step, fy = (sy - 0.5) / k_water_step;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f sum(0);
    float wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int gx = x0 + dx, gy = y0 + dy;
            if (gx < 0 || gy < 0 || gx >= m_water_nx || gy >= m_water_ny)
                continue;
            const size_t k = size_t(gy) * m_water_nx + gx;
            if (!m_sky_wet_ok[k])
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            sum += w * m_sky_wet[k];
            wsum += w;
        }
    if (!(wsum > 1e-3f))
        return false;
    e_sky = sum / wsum;
    return true;
}

float
Renderer::sun_visibility(const V3f& p, const V3f& n, Sampler& rng, bool under_water) const
{
    const float u1 = rng.next(), u2 = rng.next();
    if (!m_settings.shadows)
        return 1.0f;
    if (under_water)
        return 0.0f;
    const V3f dir = sample_cone(m_sundir, m_sun_half_angle, u1, u2);
    return occluded(m_scene_drops, offset_ray_origin(p, n), dir) ? 0.0f : 1.0f;
}

V3f
Renderer::sky_under_water(
    const V3f& p, const V3f& n, int depth, float weight, float ior, Sampler& rng) const
{
    // E_w = ∫ L_in(ω)(n·ω) dω over the hemisphere in the water, L_in the
    // radiance arriving from ω: sky through the water surface (Fresnel; its
    // radiance ×n² in water, on a cone narrowed to the critical angle) or,
    // after an internal reflection (total past 48.6°), the leaf's own light
    // coming back — the trapping that makes wet surfaces dark and saturated
    // (Lekner & Dorf 1988). One direction with pdf cos θ/π: E_w ≈ π·L_in.
    float u1, u2;
    rng.next2(u1, u2);
    const V3f dir = sample_cosine(n, u1, u2);
    const PathRay ray { offset_ray_origin(p, n), dir, {} };
    return k_pi_f * trace(ray, ior, depth + 1, weight, 1, PathKind::Lighting, rng);
}

Renderer::ProxyPoint
Renderer::proxy_point_at_hit(const Hit& h) const
{
    const uint32_t* tri = &m_proxy_indices[3 * size_t(h.prim)];
    const float w = 1.0f - h.u - h.v;
    ProxyPoint pt;
    V3f ng;
    surface(h, pt.p, ng, pt.n);
    pt.albedo = V3f(0);
    const float bw[3] = { w, h.u, h.v };
    for (int c = 0; c < 3; ++c) {
        pt.albedo += bw[c] * load3(&m_proxy_albedo[3 * tri[c]]);
        pt.k += bw[c] * m_proxy_k[tri[c]];
    }
    return pt;
}

bool
Renderer::proxy_point_under(const V3f& p, ProxyPoint& out) const
{
    double sx, sy;
    if (!m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy))
        return false;
    const double fx = sx - 0.5, fy = sy - 0.5;
    const int x0 = int(std::floor(fx)), y0 = int(std::floor(fy));
    const float wx = float(fx - x0), wy = float(fy - y0);
    V3f n(0), albedo(0);
    float k = 0, wsum = 0;
    for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) {
            const int x = x0 + dx, y = y0 + dy;
            if (x < 0 || y < 0 || x >= m_width || y >= m_height)
                continue;
            const size_t i = size_t(y) * m_width + x;
            if (m_pix_a[i] <= 0.0f)
                continue;
            const float w = (dx ? wx : 1 - wx) * (dy ? wy : 1 - wy);
            n += w * m_pix_n[i];
            albedo += w * m_pix_albedo[i];
            k += w * m_pix_k[i];
            wsum += w;
        }
    if (!(wsum > 0) || n.length() < 1e-6f)
        return false;
    out.p = p;
    out.n = n.normalized();
    out.albedo = albedo / wsum;
    out.k = k / wsum;
    return true;
}

V3f
Renderer::proxy_radiance(ProxyPoint pt, const V3f& dir, bool under_water, PathKind kind, int depth,
    float weight, Sampler& rng) const
{
    // A point of the proxy seen through (or reflected by) a droplet: the same
    // shading with interpolated albedo/normal and traced visibility.
    if (pt.n.dot(dir) > 0.0f)
        pt.n = -pt.n; // seen from behind: shade the side facing the ray
    const V3f &p = pt.p, &n = pt.n, &albedo = pt.albedo;
    const float k = pt.k;
    const float vis = sun_visibility(p, n, rng, under_water);
    const float n_dot_l = std::max(0.0f, n.dot(m_sundir));
    const float spec = specular_pow(k, n, -dir);
    if (!under_water) {
        // In air (seen in a reflection, or reached by a lighting path after it
        // left the water): sun, caustic and the unoccluded sky.
        return shade_proxy(albedo, k, n_dot_l, spec, m_esun, vis, caustic_at(p, false),
            sky_irradiance_at(p, n), V3f(0));
    }
    // Under water the direct sun is the caustic E_c (photons through the
    // water, with what the surface traps of it); the camera sees it, a
    // lighting path does not (see PathKind). The sky light: traced through
    // the water surface (sky_under_water); with env_occlusion=0 the
    // unoccluded E_sky as in I_naug; with caustics=0 the droplet blocks it.
    const V3f e_caustic = kind == PathKind::Camera ? caustic_at(p, true) : V3f(0);
    V3f e_sky(0);
    if (rng.water_returns && kind == PathKind::Lighting) {
        // Gathering the map: this path came back to the leaf under water.
        double sx, sy;
        if (m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy)) {
            const int ix = std::clamp(int(std::floor(sx)), 0, m_width - 1),
                      iy = std::clamp(int(std::floor(sy)), 0, m_height - 1);
            rng.water_returns->push_back({ uint32_t(size_t(iy) * m_width + ix), weight });
        } else {
            rng.water_returns->push_back({ uint32_t(-1), weight });
        }
        return V3f(0);
    }
    if (!m_settings.env_occlusion) {
        e_sky = sky_irradiance_at(p, n);
    } else if (m_settings.caustics && sky_wet_at(p, e_sky)) {
        // the map (water_pass)
    } else if (m_settings.caustics && depth < m_settings.depth) {
        // No map here (outside the image): the path goes on with the leaf's
        // albedo (Russian roulette under `cutoff`).
        ++m_water_fallbacks;
        float next = weight * std::max({ albedo.x, albedo.y, albedo.z });
        float scale = 1.0f;
        if (next < m_settings.cutoff) {
            const float q = next / m_settings.cutoff;
            if (q > 0.0f && rng.next() < q) {
                scale = 1.0f / q;
                next = m_settings.cutoff;
            } else {
                next = 0.0f;
            }
        }
        if (next > 0.0f)
            e_sky = scale * sky_under_water(p, n, depth, next, m_settings.ior, rng);
    }
    return shade_proxy(albedo, k, n_dot_l, spec, m_esun, vis, e_caustic, e_sky, V3f(0));
}

void
Renderer::surface_differentials(const Hit& h, const PathRay& ray, const V3f& p, const V3f& ng,
    const V3f& ns, V3f dp[2], V3f dn[2]) const
{
    // The offset rays o + do + t(d + dd) meet the tangent plane n_g·(x − p) = 0
    // at p + dp; barycentric changes (du, dv) from dp = du·e1 + dv·e2 (least
    // squares in the triangle's plane); the interpolated vertex normal changes
    // by du(n1 − n0) + dv(n2 − n0), normalised to first order.
    const DropletGeometry& d = m_droplets[h.geom - 1];
    const uint32_t* tri = &d.indices[3 * size_t(h.prim)];
    const V3f p0 = load3(&d.positions[3 * tri[0]]), p1 = load3(&d.positions[3 * tri[1]]),
              p2 = load3(&d.positions[3 * tri[2]]);
    const V3f n0 = load3(&d.normals[3 * tri[0]]), n1 = load3(&d.normals[3 * tri[1]]),
              n2 = load3(&d.normals[3 * tri[2]]);
    const V3f e1 = p1 - p0, e2 = p2 - p0;
    const float a11 = e1.dot(e1), a12 = e1.dot(e2), a22 = e2.dot(e2);
    const float det = a11 * a22 - a12 * a12;
    const V3f raw = (1.0f - h.u - h.v) * n0 + h.u * n1 + h.v * n2;
    const float raw_len = raw.length();
    const V3f offsets_o[2] = { ray.fp.dodx, ray.fp.dody },
              offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
    for (int k = 0; k < 2; ++k) {
        const V3f o = ray.org + offsets_o[k], dir = ray.dir + offsets_d[k];
        const float denom = ng.dot(dir);
        dp[k] = std::fabs(denom) > 1e-12f ? o + (ng.dot(p - o) / denom) * dir - p : V3f(0);
        dn[k] = V3f(0);
        if (std::fabs(det) > 0.0f && raw_len > 1e-12f) {
            const float b1 = e1.dot(dp[k]), b2 = e2.dot(dp[k]);
            const float du = (a22 * b1 - a12 * b2) / det, dv = (a11 * b2 - a12 * b1) / det;
            const V3f draw = du * (n1 - n0) + dv * (n2 - n0);
            dn[k] = (draw - draw.dot(ns) * ns) / raw_len;
        }
        if (!finite3(dp[k]) || !finite3(dn[k]))
            dp[k] = dn[k] = V3f(0);
    }
}

V3f
Renderer::trace(PathRay ray, float ior, int depth, float weight, int inside, PathKind kind,
    Sampler& rng, const Hit* known) const
{
    for (;;) {
        // In water the next surface is a droplet's (its base lies on the
        // proxy and is handled below), so the small droplet scene suffices.
        const Hit h = known ? *known
                            : intersect(inside > 0 ? m_scene_drops : m_scene_all, ray.org, ray.dir);
        known = nullptr;
        if (!h.valid)
            return escape_radiance(ray, kind, rng);
        if (h.geom == k_proxy_geom)
            return proxy_radiance_at_hit(h, ray.dir, inside > 0, kind, depth, weight, rng);
        const DropletGeometry& d = m_droplets[h.geom - 1];
        V3f p, ng, ns;
        surface(h, p, ng, ns);
        const bool entering = ray.dir.dot(ng) < 0.0f;
        if (d.is_base[h.prim] && entering) {
            // A base met from below: the ray starts on the leaf under this
            // droplet (the water map's paths). The leaf,
            // not the base, is the boundary of the water there.
            ray.org = offset_ray_origin(p, -ng);
            ray.fp.dodx += ray.fp.dddx * h.t; // a straight segment: origins move with t
            ray.fp.dody += ray.fp.dddy * h.t;
            continue;
        }
        if (!entering && inside == 0)
            inside = 1; // the ray started in water (e.g. a proxy point under a droplet)
        if (inside > 0 && d.is_base[h.prim]) {
            // The droplet's base lies on the proxy: under water we see the leaf.
            // Its pixel's data where the base point is in the image, else the
            // proxy mesh below.
            ProxyPoint leaf;
            if (proxy_point_under(p, leaf))
                return proxy_radiance(leaf, ray.dir, true, kind, depth, weight, rng);
            const Hit proxy_hit
                = intersect(m_scene_proxy, ray.org - ray.dir * 1e-4f, ray.dir, h.t + 2e-4f);
            if (proxy_hit.valid)
                return proxy_radiance_at_hit(proxy_hit, ray.dir, true, kind, depth, weight, rng);
            // no proxy below: the base behaves as a water–air interface
        }
        V3f dp[2] = { V3f(0), V3f(0) }, dn[2] = { V3f(0), V3f(0) };
        if (ray.fp.valid)
            surface_differentials(h, ray, p, ng, ns, dp, dn);
        // Overlapping droplets: water to water, no interface.
        if ((entering && inside > 0) || (!entering && inside > 1)) {
            inside += entering ? 1 : -1;
            ray.org = offset_ray_origin(p, entering ? -ng : ng);
            ray.fp.dodx = dp[0], ray.fp.dody = dp[1];
            continue;
        }
        if (depth >= m_settings.depth)
            return escape_radiance(ray, kind, rng);
        const float eta_i = entering ? 1.0f : ior, eta_t = entering ? ior : 1.0f;
        const V3f ng_in = entering ? ng : -ng; // geometric normal on the incident side
        V3f n = ns;
        if (n.dot(ng_in) < 0.0f) {
            n = -n;
            dn[0] = -dn[0], dn[1] = -dn[1];
        }
        const V3f& dir = ray.dir;
        const float cos_i = std::max(0.0f, -dir.dot(n));
        const float R = fresnel_dielectric(cos_i, eta_i, eta_t);
        V3f result(0);
        // A branch whose throughput falls under `cutoff` goes on with
        // probability throughput/cutoff and its weight divided by that
        // (Russian roulette: unbiased, and few rays are spent on faint light).
        auto keep = [&](float& branch, float w) {
            if (w > m_settings.cutoff)
                return true;
            if (w <= 0.0f)
                return false;
            const float q = w / m_settings.cutoff;
            if (rng.next() >= q)
                return false;
            branch /= q;
            return true;
        };
        // Direction differentials of the two branches (pbrt-v3 §10.1.3):
        // reflection r = d − 2(d·n)n, refraction t = ηd + μn with
        // μ = η cos_i − cos_t, each differentiated along the footprint.
        auto next_footprint = [&](const V3f ddir[2]) {
            Footprint f = ray.fp;
            f.dodx = dp[0], f.dody = dp[1], f.dddx = ddir[0], f.dddy = ddir[1];
            return f;
        };
        float Rw = R;
        // Reflected branch.
        if (keep(Rw, weight * R)) {
            V3f r = reflect(dir, n);
            V3f dr[2] = { V3f(0), V3f(0) };
            const bool bent = r.dot(ng_in) <= 0.0f;
            if (bent)
                r = reflect(dir, ng_in); // shading normal bent it through the surface
            const V3f& rn = bent ? ng_in : n;
            const V3f offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
            for (int k = 0; k < 2 && ray.fp.valid; ++k) {
                const V3f dnk = bent ? V3f(0) : dn[k];
                dr[k] = offsets_d[k]
                    - 2.0f * ((offsets_d[k].dot(rn) + dir.dot(dnk)) * rn + dir.dot(rn) * dnk);
            }
            result += Rw
                * trace({ offset_ray_origin(p, ng_in), r, next_footprint(dr) }, ior, depth + 1,
                    weight * Rw, inside, kind, rng);
        }
        // Transmitted branch, T = 1 − R. Radiance crossing into a medium of
        // index η_t is scaled by (η_t/η_i)² (L/η² is invariant along a ray),
        // so what this ray sees is (η_i/η_t)² times what the new ray sees:
        // the factors cancel on a path that goes in and out, and a leaf seen
        // under water keeps its 1/n² (docs/design.md §4).
        const float T = 1.0f - R;
        float Tw = T;
        if (T > 0.0f && keep(Tw, weight * T)) {
            const float eta = eta_i / eta_t;
            V3f t(0.0f);
            V3f tn = n;
            V3f tdn[2] = { dn[0], dn[1] };
            if (!refract(dir, n, eta, t) || t.dot(ng_in) >= 0.0f) {
                refract(dir, ng_in, eta, t);
                tn = ng_in;
                tdn[0] = tdn[1] = V3f(0);
            }
            if (t.dot(ng_in) < 0.0f) {
                V3f dt[2] = { V3f(0), V3f(0) };
                const float ci = std::max(0.0f, -dir.dot(tn)), ct = std::max(1e-6f, -t.dot(tn));
                const float mu = eta * ci - ct;
                const V3f offsets_d[2] = { ray.fp.dddx, ray.fp.dddy };
                for (int k = 0; k < 2 && ray.fp.valid; ++k) {
                    const float dci = -(offsets_d[k].dot(tn) + dir.dot(tdn[k]));
                    const float dct = eta * eta * ci * dci / ct;
                    const float dmu = eta * dci - dct;
                    dt[k] = eta * offsets_d[k] + mu * tdn[k] + dmu * tn;
                }
                const float radiance_scale = eta * eta;
                result += (Tw * radiance_scale)
                    * trace({ offset_ray_origin(p, -ng_in), t, next_footprint(dt) }, ior, depth + 1,
                        weight * Tw, entering ? inside + 1 : inside - 1, kind, rng);
            }
        }
        return result;
    }
}

V3f
Renderer::trace_dispersive(const PathRay& ray, PathKind kind, Sampler& rng, const Hit* known) const
{
    static const float ior_rgb[3] = { 1.3315f, 1.3354f, 1.3396f }; // Daimon–Masumura
    V3f out;
    for (int c = 0; c < 3; ++c)
        out[c] = trace(ray, ior_rgb[c], 0, 1.0f, 0, kind, rng, known)[c];
    return out;
}

} // namespace dfx::render
