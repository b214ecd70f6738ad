// SPDX-License-Identifier: Apache-2.0
// The camera pass: I_naug at every pixel, then the camera samples of the
// footprint (README "The maths": camera paths, adaptive sampling), then the
// output images and passes.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/layouts.h>

#include "renderer.h"

namespace dfx::render {

/// What the camera pass shares between pixels: the I_naug shading, the
/// footprint, the sky-light grid, the sampling plan, and the per-pixel outputs.
struct CameraFrame {
    int W = 0, H = 0, nch = 0;
    std::vector<float> photo, naug, aug;
    std::vector<V3f> e_env;
    std::vector<float> n_dot_l, n_dot_h;
    std::vector<uint8_t> mask;
    SkyGrid grid;
    int sx = 1, sy = 1, spp = 1;
    bool adaptive = false;
    std::vector<int> first_pass, rest_pass;
    std::vector<float> coverage, shadow;
    std::vector<V3f> droplet_rgb, caustic_rad;
    std::vector<uint32_t> droplet_id; ///< the input mesh most samples met, + 1 (0: none)
    // Depth of field: pixels whose lens rays may see a change (the footprint
    // grown by the largest circle of confusion) and ΔE_env per pixel.
    bool lens = false;
    std::vector<uint8_t> lens_mask;
    std::vector<V3f> delta_px;
};

// I_naug everywhere: the proxy shading without droplets (photo off the proxy),
// and how far it is from the photo.
void
Renderer::naug_pass(CameraFrame& f, DropletRenderStats& stats) const
{
    const int W = f.W, H = f.H, nch = f.nch;
    const size_t n = size_t(W) * H;
    f.naug = f.photo;
    f.e_env.assign(n, V3f(0));
    f.n_dot_l.assign(n, 0.0f);
    f.n_dot_h.assign(n, 0.0f);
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
            f.e_env[i] = pixel_sky_irradiance(i, nn);
            f.n_dot_l[i] = std::max(0.0f, nn.dot(m_sundir));
            f.n_dot_h[i] = specular_pow(m_pix_k[i], nn, to_viewer);
            const V3f L = shade_proxy(m_pix_albedo[i], m_pix_k[i], f.n_dot_l[i], f.n_dot_h[i],
                m_esun, 1.0f, V3f(0), f.e_env[i], V3f(0));
            for (int c = 0; c < 3; ++c) {
                f.naug[i * nch + c] = L[c];
                if (m_pix_a[i] >= 0.999f) {
                    row_num[size_t(y)] += std::fabs(double(L[c]) - f.photo[i * nch + c]);
                    row_den[size_t(y)] += std::fabs(double(f.photo[i * nch + c]));
                }
            }
        }
    });
    double rel_num = 0, rel_den = 0;
    for (int y = 0; y < H; ++y)
        rel_num += row_num[size_t(y)], rel_den += row_den[size_t(y)];
    stats.naug_mean_relative_error = rel_den > 0 ? rel_num / rel_den : 0.0;
}

// Conservative per-pixel test before any shadow ray: can a ray towards the sun
// disc from anywhere in this pixel's footprint pass within a droplet's bounding
// sphere? If not, every sample is lit and no ray is needed.
bool
Renderer::may_be_shadowed(const V3f& p, int x, int y) const
{
    if (!m_settings.shadows)
        return false;
    const float pixel_angle = float(1.5 / std::max(1e-9, m_camera.focal_pixels));
    const float sin_half = std::sin(m_sun_half_angle);
    const int tx = std::clamp(x / k_tile, 0, m_tiles_x - 1),
              ty = std::clamp(y / k_tile, 0, m_tiles_y - 1);
    const float slack = pixel_angle * p.length() * 4.0f; // footprint of q, generous
    for (int j : m_tile_casters[size_t(ty) * m_tiles_x + tx]) {
        const V3f to_c = m_sphere_centre[j] - p;
        const float R = m_sphere_radius[j];
        const float t = to_c.dot(m_sundir);
        if (t < -(R + slack))
            continue; // behind the point, away from the sun
        const float dist2 = std::max(0.0f, to_c.length2() - t * t);
        const float reach = R + slack + std::max(0.0f, t) * sin_half * 1.01f;
        if (dist2 <= reach * reach)
            return true;
    }
    return false;
}

/// One pixel of the footprint: its camera samples (adaptive) and outputs.
class PixelTracer {
public:
    PixelTracer(const Renderer& r, CameraFrame& f, int x, int y, size_t& rays)
        : R(r)
        , F(f)
        , x(x)
        , y(y)
        , i(size_t(y) * f.W + x)
        , rays(rays)
    {
    }
    /// False when nothing changes at this pixel (I_aug = I_naug there).
    bool render();
    bool render_lens();

private:
    struct SampleResult {
        float hit = 0; // 1: the sample met a droplet
        bool near_sun = false; // a path escaped near the sun disc
        V3f L { 0 }; // its radiance (the I_naug value where nothing changes)
        V3f L_drop { 0 }; // the droplet part: L × hit
        unsigned geom = 0; // the droplet geometry it met first (hit)
        float blocked = 0; // sun blocked on the proxy part
        float vis = 1; // sun visibility of a proxy sample
        V3f base { 0 }; // the radiance along the sample's ray without droplets
        V3f caustic { 0 }; // caustic radiance of its proxy point (lens samples)
    };
    const V3f& delta();
    V3f direct_caustic(const V3f& q) const;
    void proxy_point(const V3f& dir, V3f& q, float& t_proxy) const;
    Hit camera_hit(const V3f& dir, V3f& q, float t_proxy);
    /// A camera sample's random stream, its jitter in its image stratum
    /// (ux, uy) and its position in the pixel (jx, jy), in [0, 1).
    struct Stratum {
        Sampler rng;
        float ux = 0, uy = 0, jx = 0, jy = 0;
    };
    Stratum stratum(int s) const;
    SampleResult sample(int s);
    SampleResult lens_sample(int s);
    bool pixel_of(const V3f& p, size_t& j, int& jx, int& jy) const;
    void accumulate(const SampleResult& r);
    int adaptive_samples();
    bool corners_agree(bool all_hit, bool all_lit);

    const Renderer& R;
    CameraFrame& F;
    const int x, y;
    const size_t i;
    size_t& rays;
    bool on_proxy = false, camera_rays = false, shadow_rays = false, edge = false;
    V3f base { 0 }, nn { 0 }, pp { 0 };
    uint64_t pixel_shift = 0;
    double diff[3] = { 0, 0, 0 }, drop[3] = { 0, 0, 0 };
    double hits = 0, blocked = 0, caustic[3] = { 0, 0, 0 };
    std::vector<std::pair<unsigned, int>> geom_hits; // droplet geometry → samples that met it
    uint32_t droplet_id() const;
    std::vector<int> lens_perm; // sample → lens stratum (render_lens)
    bool delta_done = false;
    V3f delta_value { 0 };
};

// ΔE_env once per pixel (it is smooth), shared by all samples. Evaluated when
// a sample first sees the proxy directly (never for pixels whose samples all
// meet a droplet); its own random stream, so the value does not depend on when.
const V3f&
PixelTracer::delta()
{
    if (!delta_done && on_proxy)
        delta_value = R.sky_delta(F.grid, F.mask, i, x, y);
    delta_done = true;
    return delta_value;
}

// E_c where the camera sees the proxy directly: this pixel's, but at a pixel
// whose centre lies under a droplet's contact line the sample sees the leaf
// just outside it, in air.
V3f
PixelTracer::direct_caustic(const V3f& q) const
{
    return R.m_pix_wet[i] ? R.caustic_at(q, false) : R.m_pix_caustic[i];
}

// Where a camera ray meets the proxy: on the pixel's tangent plane (the PROXY
// image is the camera's first proxy hit) when close to the pixel's point.
void
PixelTracer::proxy_point(const V3f& dir, V3f& q, float& t_proxy) const
{
    q = pp;
    t_proxy = k_inf;
    if (!on_proxy)
        return;
    const float dn = dir.dot(nn);
    const float t = dn != 0.0f ? pp.dot(nn) / dn : -1.0f;
    const V3f qt = t * dir;
    if (t > 0.0f && (qt - pp).length() < R.m_plane_tolerance * pp.length())
        q = qt, t_proxy = t;
    else
        t_proxy = pp.length2() / std::max(1e-20f, dir.dot(pp));
}

// The camera ray against the droplets alone; partly covered pixels test the
// proxy too, as some samples miss it and may see a droplet behind its silhouette.
Hit
PixelTracer::camera_hit(const V3f& dir, V3f& q, float t_proxy)
{
    Hit h = edge ? R.intersect(R.m_scene_all, V3f(0), dir)
                 : R.intersect(R.m_scene_drops, V3f(0), dir, t_proxy * 1.001f);
    ++rays;
    if (edge && h.valid && h.geom == k_proxy_geom) {
        V3f ng, ns;
        R.surface(h, q, ng, ns);
        h.valid = false;
    }
    return h;
}

// The random stream and image position of camera sample s (pinhole and lens
// samples alike): its sky-under-water direction stratum is another
// permutation of the sx × sy strata than its image position's; (ux, uy) is
// the jitter inside its image stratum, (jx, jy) the position in the pixel.
PixelTracer::Stratum
PixelTracer::stratum(int s) const
{
    const int gsx = F.sx, gsy = F.sy;
    Stratum sv { Sampler { R.m_settings.seed, uint64_t(i), uint64_t(s) } };
    const uint64_t n_strata = uint64_t(gsx) * gsy;
    sv.rng.stratum = int((uint64_t(s) * coprime_step(n_strata) + pixel_shift) % n_strata);
    sv.rng.strata_x = gsx, sv.rng.strata_y = gsy;
    sv.ux = sv.rng.next();
    sv.uy = sv.rng.next();
    sv.jx = (float(s % gsx) + sv.ux) / float(gsx);
    sv.jy = (float(s / gsx) + sv.uy) / float(gsy);
    return sv;
}

// One camera sample s of the sx × sy grid of strata.
PixelTracer::SampleResult
PixelTracer::sample(int s)
{
    if (F.lens)
        return lens_sample(s);
    const int gsx = F.sx, gsy = F.sy;
    const DropletRenderSettings& st = R.m_settings;
    SampleResult r;
    r.L = base;
    r.base = base;
    Stratum sv = stratum(s);
    Sampler& rng = sv.rng;
    const float ux = sv.ux, uy = sv.uy, jx = sv.jx, jy = sv.jy;
    const Imath::V3d dd = R.m_camera.ray_direction(x + jx, y + jy);
    const V3f dir(float(dd.x), float(dd.y), float(dd.z));
    V3f q;
    float t_proxy;
    proxy_point(dir, q, t_proxy);
    const Hit h = camera_rays ? camera_hit(dir, q, t_proxy) : Hit();
    if (h.valid) {
        // The footprint of one stratum: the ray to the next stratum across
        // (1/gsx) and down (1/gsy).
        PathRay ray { V3f(0), dir, {} };
        const Imath::V3d ddx = R.m_camera.ray_direction(x + jx + 1.0 / gsx, y + jy);
        const Imath::V3d ddy = R.m_camera.ray_direction(x + jx, y + jy + 1.0 / gsy);
        ray.fp.valid = true;
        ray.fp.dddx = V3f(float(ddx.x), float(ddx.y), float(ddx.z)) - dir;
        ray.fp.dddy = V3f(float(ddy.x), float(ddy.y), float(ddy.z)) - dir;
        ray.fp.centre_x = 0.5f - ux, ray.fp.centre_y = 0.5f - uy;
        r.L = st.dispersion ? R.trace_dispersive(ray, PathKind::Camera, rng, &h)
                            : R.trace(ray, st.ior, 0, 1.0f, 0, PathKind::Camera, rng, &h);
        r.hit = 1;
        r.geom = h.geom;
        r.L_drop = r.L;
        r.near_sun = rng.near_sun;
        return r;
    }
    if (!on_proxy)
        return r; // not our surface: the photo stays (I_naug)
    // The proxy seen directly: the pixel's own albedo and normal, visibility
    // from where this sample meets the proxy.
    r.vis = shadow_rays ? R.sun_visibility(q, nn, rng) : 1.0f;
    r.blocked = 1.0f - r.vis;
    r.L = shade_proxy(R.m_pix_albedo[i], R.m_pix_k[i], F.n_dot_l[i], F.n_dot_h[i], R.m_esun, r.vis,
        direct_caustic(q), F.e_env[i], delta());
    return r;
}

// The pixel whose PROXY point stands for world point p (pinhole projection).
bool
PixelTracer::pixel_of(const V3f& p, size_t& j, int& jx, int& jy) const
{
    double sx = 0, sy = 0;
    if (!R.m_camera.project(Imath::V3d(p.x, p.y, p.z), sx, sy) || !(sx >= 0) || !(sy >= 0)
        || sx >= F.W || sy >= F.H)
        return false;
    jx = int(sx), jy = int(sy);
    j = size_t(jy) * F.W + jx;
    return true;
}

// One sample through the thin lens. Its value is the change the droplets make
// along its ray: the proxy point it meets is shaded with that point's pixel
// (albedo, normal, sky, caustic, ΔE_env, sun visibility traced from the
// point), and `base` is that pixel's I_naug, so away from the droplets every
// sample changes nothing and the photo keeps its own blur exactly.
PixelTracer::SampleResult
PixelTracer::lens_sample(int s)
{
    const int gsx = F.sx, gsy = F.sy;
    const DropletRenderSettings& st = R.m_settings;
    SampleResult r;
    r.L = base;
    r.base = base;
    Stratum sv = stratum(s);
    Sampler& rng = sv.rng;
    const float ux = sv.ux, uy = sv.uy, jx = sv.jx, jy = sv.jy;
    // The lens point: its stratum by the pixel's random permutation (a linear
    // one would tie lens and image position together and focus a glint the
    // lens should spread), mapped onto the disc.
    const int ls = lens_perm[size_t(s)];
    float lx = 0, ly = 0;
    // Two draws in a fixed order (as arguments of one call their order would
    // be the compiler's choice, and a Clang build would render other bits).
    const float lens_v = rng.next();
    const float lens_u = rng.next();
    concentric_disc(
        (float(ls % gsx) + lens_u) / float(gsx), (float(ls / gsx) + lens_v) / float(gsy), lx, ly);
    Imath::V3d od, dd;
    lens_ray(R.m_camera, R.m_lens, x + jx, y + jy, lx, ly, od, dd);
    const V3f org(float(od.x), float(od.y), float(od.z));
    const V3f dir(float(dd.x), float(dd.y), float(dd.z));
    const Hit h = R.intersect(R.m_scene_all, org, dir);
    ++rays;
    if (!h.valid)
        return r; // the background: the photo stays
    size_t j = 0;
    int px = 0, py = 0;
    if (h.geom == k_proxy_geom) {
        const V3f q = org + h.t * dir;
        if (!pixel_of(q, j, px, py) || R.m_pix_a[j] <= 0.0f)
            return r;
        r.base = V3f(load3(&F.naug[j * F.nch]));
        const V3f nj = R.m_pix_n[j];
        const bool shadowed = (F.mask[j] & (Renderer::k_fp_camera | Renderer::k_fp_shadow))
            && R.may_be_shadowed(q, px, py);
        r.vis = shadowed ? R.sun_visibility(q, nj, rng) : 1.0f;
        r.blocked = 1.0f - r.vis;
        const V3f e_c = R.m_pix_wet[j] ? R.caustic_at(q, false) : R.m_pix_caustic[j];
        r.L = shade_proxy(R.m_pix_albedo[j], R.m_pix_k[j], F.n_dot_l[j], F.n_dot_h[j], R.m_esun,
            r.vis, e_c, F.e_env[j], F.delta_px[j]);
        r.caustic = cw_mul(R.m_pix_albedo[j], e_c) * (1.0f / k_pi_f);
        return r;
    }
    // A droplet: without it the ray would see the proxy behind it (or the
    // photo in its direction).
    const Hit hp = R.intersect(R.m_scene_proxy, org, dir);
    ++rays;
    const V3f behind = hp.valid ? org + hp.t * dir : org + 1e4f * dir;
    if (pixel_of(behind, j, px, py))
        r.base = V3f(load3(&F.naug[j * F.nch]));
    // The footprint of one sample: its image stratum grown by what its lens
    // stratum spans at the droplet's depth (a side of c·√(π/n) pixels), so a
    // glint — the sun's image at about that depth — is integrated over both
    // and its energy spreads over the circle of confusion without a lottery of
    // which lens point saw it. The panorama seen in the droplet blurs alike.
    const V3f hit_point = org + h.t * dir;
    const double coc = coc_radius_pixels(R.m_camera, R.m_lens, hit_point.dot(R.camera_axis()));
    const uint64_t n_strata = uint64_t(gsx) * gsy;
    const float grow = float(1.0 + coc * std::sqrt(k_pi / double(n_strata)) * gsx);
    PathRay ray { org, dir, {} };
    const Imath::V3d d0 = R.m_camera.ray_direction(x + jx, y + jy);
    const Imath::V3d ddx = R.m_camera.ray_direction(x + jx + 1.0 / gsx, y + jy) - d0;
    const Imath::V3d ddy = R.m_camera.ray_direction(x + jx, y + jy + 1.0 / gsy) - d0;
    ray.fp.valid = true;
    ray.fp.dddx = grow * V3f(float(ddx.x), float(ddx.y), float(ddx.z));
    ray.fp.dddy = grow * V3f(float(ddy.x), float(ddy.y), float(ddy.z));
    ray.fp.centre_x = 0.5f - ux, ray.fp.centre_y = 0.5f - uy;
    r.L = st.dispersion ? R.trace_dispersive(ray, PathKind::Camera, rng, &h)
                        : R.trace(ray, st.ior, 0, 1.0f, 0, PathKind::Camera, rng, &h);
    r.hit = 1;
    r.geom = h.geom;
    // The sample adds its change along its ray, L − base, to this pixel's
    // I_naug: its droplet part is that sum, so that where every sample meets
    // a droplet the droplets layer is I_aug (README "Passes").
    r.L_drop = r.L + (base - r.base);
    r.near_sun = rng.near_sun;
    return r;
}

void
PixelTracer::accumulate(const SampleResult& r)
{
    hits += r.hit;
    blocked += r.blocked;
    if (r.hit > 0) {
        auto it = std::find_if(geom_hits.begin(), geom_hits.end(),
            [&](const std::pair<unsigned, int>& g) { return g.first == r.geom; });
        if (it == geom_hits.end())
            geom_hits.emplace_back(r.geom, 1);
        else
            ++it->second;
    }
    for (int c = 0; c < 3; ++c) {
        diff[c] += double(r.L[c]) - double(r.base[c]);
        drop[c] += r.L_drop[c];
        caustic[c] += r.caustic[c];
    }
}

// The droplet most of the pixel's samples met (the lower id on a tie), as its
// input mesh index + 1; 0 when none did.
uint32_t
PixelTracer::droplet_id() const
{
    uint32_t best_id = 0;
    int best = 0;
    for (const auto& [geom, count] : geom_hits) {
        const uint32_t id = uint32_t(R.m_droplets[geom - 1].source_index) + 1;
        if (count > best || (count == best && id < best_id))
            best_id = id, best = count;
    }
    return best_id;
}

// The pixel's four corners: a droplet silhouette or a shadow edge inside the
// pixel shows as a disagreement with the first pass there.
bool
PixelTracer::corners_agree(bool all_hit, bool all_lit)
{
    for (int k = 0; k < 4; ++k) {
        const Imath::V3d dd = R.m_camera.ray_direction(x + (k & 1), y + (k >> 1));
        const V3f dir(float(dd.x), float(dd.y), float(dd.z));
        V3f q;
        float t_proxy;
        proxy_point(dir, q, t_proxy);
        const bool hit = camera_rays && camera_hit(dir, q, t_proxy).valid;
        if (hit != all_hit)
            return false;
        if (!hit && on_proxy && shadow_rays) {
            Sampler crng { R.m_settings.seed, uint64_t(i), uint64_t(F.spp + k) };
            const float v = R.sun_visibility(q, nn, crng);
            if ((v > 0.5f) != all_lit)
                return false;
        }
    }
    return true;
}

// Adaptive: a first pass of one sample per 2×2 strata block; if they agree —
// all on droplets with radiance within `adaptive` of each other, or all on the
// proxy with the same sun visibility — and the pixel's four corners agree too
// (no silhouette or shadow edge crosses the pixel), the first pass is the
// pixel. Otherwise every sample is taken. Returns the samples taken.
int
PixelTracer::adaptive_samples()
{
    const int n_first = F.adaptive ? int(F.first_pass.size()) : 0;
    if (n_first == 0 || edge) {
        for (int s = 0; s < F.spp; ++s)
            accumulate(sample(s));
        return F.spp;
    }
    std::array<SampleResult, 64> first;
    int nh = 0, nlit = 0;
    bool near_sun = false;
    V3f lo(k_inf), hi(-k_inf), sum(0);
    for (int k = 0; k < n_first; ++k) {
        first[k] = sample(F.first_pass[k]);
        nh += first[k].hit > 0.5f;
        nlit += first[k].vis > 0.5f;
        near_sun = near_sun || first[k].near_sun;
        for (int c = 0; c < 3; ++c) {
            lo[c] = std::min(lo[c], first[k].L[c]);
            hi[c] = std::max(hi[c], first[k].L[c]);
        }
        sum += first[k].L;
    }
    // A first-pass sample stands for a 2×2 block of strata: if its doubled
    // footprint came near the sun disc, a glint may lie in the strata it did
    // not take.
    bool agree = false;
    if (near_sun) {
        agree = false;
    } else if (nh == n_first) {
        const V3f mean = sum / float(n_first);
        const float scale = std::max({ mean.x, mean.y, mean.z, base.x, base.y, base.z, 1e-6f });
        agree
            = std::max({ hi.x - lo.x, hi.y - lo.y, hi.z - lo.z }) <= R.m_settings.adaptive * scale;
    } else if (nh == 0) {
        agree = !on_proxy || nlit == 0 || nlit == n_first;
    }
    agree = agree && corners_agree(nh == n_first, nlit == n_first);
    for (int k = 0; k < n_first; ++k)
        accumulate(first[k]);
    if (agree)
        return n_first;
    for (int s : F.rest_pass)
        accumulate(sample(s));
    return F.spp;
}

bool
PixelTracer::render()
{
    if (F.lens)
        return render_lens();
    const uint8_t flags = F.mask[i];
    on_proxy = R.m_pix_a[i] > 0.0f;
    if (!flags || (!on_proxy && !(flags & Renderer::k_fp_camera)))
        return false;
    const int nch = F.nch;
    base = V3f(load3(&F.naug[i * nch]));
    nn = R.m_pix_n[i], pp = R.m_pix_p[i];
    pixel_shift = mix64(uint64_t(i) ^ (uint64_t(R.m_settings.seed) << 40));
    camera_rays = flags & Renderer::k_fp_camera;
    shadow_rays
        = (flags & (Renderer::k_fp_camera | Renderer::k_fp_shadow)) && R.may_be_shadowed(pp, x, y);
    edge = R.m_pix_a[i] < 1.0f;
    int used = F.spp;
    if (!camera_rays && !shadow_rays) {
        // No ray can change here but the sky or a caustic: every sample would
        // give the same value.
        const V3f L = shade_proxy(R.m_pix_albedo[i], R.m_pix_k[i], F.n_dot_l[i], F.n_dot_h[i],
            R.m_esun, 1.0f, direct_caustic(pp), F.e_env[i], delta());
        for (int c = 0; c < 3; ++c)
            diff[c] = F.spp * (double(L[c]) - double(base[c]));
    } else {
        used = adaptive_samples();
    }
    for (int c = 0; c < 3; ++c) {
        float v = float(double(base[c]) + diff[c] / used);
        if (!std::isfinite(v))
            v = base[c];
        F.aug[i * nch + c] = diff[c] == 0.0 ? base[c] : v;
        F.droplet_rgb[i][c] = float(drop[c] / used);
    }
    F.coverage[i] = float(hits / used);
    F.shadow[i] = float(blocked / used);
    F.droplet_id[i] = droplet_id();
    if (on_proxy)
        F.caustic_rad[i] = cw_mul(R.m_pix_albedo[i], direct_caustic(pp)) * (1.0f / k_pi_f);
    return true;
}

// Through the lens every pixel of the grown footprint takes all its samples.
bool
PixelTracer::render_lens()
{
    if (!F.lens_mask[i])
        return false;
    const int nch = F.nch;
    on_proxy = R.m_pix_a[i] > 0.0f;
    base = V3f(load3(&F.naug[i * nch]));
    nn = R.m_pix_n[i], pp = R.m_pix_p[i];
    pixel_shift = mix64(uint64_t(i) ^ (uint64_t(R.m_settings.seed) << 40));
    lens_perm.resize(size_t(F.spp));
    std::iota(lens_perm.begin(), lens_perm.end(), 0);
    for (int k = F.spp - 1; k > 0; --k) // Fisher–Yates from the pixel's hash stream
        std::swap(lens_perm[size_t(k)],
            lens_perm[size_t(
                mix64(pixel_shift + 0x9e3779b97f4a7c15ULL * uint64_t(k)) % uint64_t(k + 1))]);
    for (int s = 0; s < F.spp; ++s)
        accumulate(sample(s));
    const int used = F.spp;
    for (int c = 0; c < 3; ++c) {
        float v = float(double(base[c]) + diff[c] / used);
        if (!std::isfinite(v))
            v = base[c];
        F.aug[i * nch + c] = diff[c] == 0.0 ? base[c] : v;
        F.droplet_rgb[i][c] = float(drop[c] / used);
        F.caustic_rad[i][c] = float(caustic[c] / used);
    }
    F.coverage[i] = float(hits / used);
    F.shadow[i] = float(blocked / used);
    F.droplet_id[i] = droplet_id();
    return true;
}

// Depth of field: ΔE_env at every footprint pixel (lens samples look it up at
// the pixel they meet), and the footprint grown by the largest circle of
// confusion of the proxy and the droplets, so every pixel whose lens rays may
// see a change is traced.
void
Renderer::prepare_lens(CameraFrame& f, DropletRenderStats& stats) const
{
    const int W = f.W, H = f.H;
    const size_t n = size_t(W) * H;
    f.lens = true;
    f.adaptive = false;
    f.delta_px.assign(n, V3f(0));
    tbb::parallel_for(0, H, [&](int y) {
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            if (m_pix_a[i] > 0.0f && (f.mask[i] & k_fp_env))
                f.delta_px[i] = sky_delta(f.grid, f.mask, i, x, y);
        }
    });
    const V3f axis = camera_axis();
    double coc = 0;
    for (size_t i = 0; i < n; ++i)
        if (f.mask[i] && m_pix_a[i] > 0.0f)
            coc = std::max(coc, coc_radius_pixels(m_camera, m_lens, m_pix_p[i].dot(axis)));
    for (size_t j = 0; j < m_sphere_centre.size(); ++j)
        for (const float side : { -1.0f, 1.0f }) {
            const float depth = m_sphere_centre[j].dot(axis) + side * m_sphere_radius[j];
            coc = std::max(coc, coc_radius_pixels(m_camera, m_lens, std::max(1e-6f, depth)));
        }
    stats.max_coc_pixels = coc;
    const int r = int(std::ceil(std::min(coc, double(k_dof_max_coc_pixels)))) + 1;
    // Square dilation, separable: rows, then columns.
    std::vector<uint8_t> rows(n, 0);
    f.lens_mask.assign(n, 0);
    tbb::parallel_for(0, H, [&](int y) {
        for (int x = 0; x < W; ++x) {
            uint8_t any = 0;
            for (int k = std::max(0, x - r); k <= std::min(W - 1, x + r) && !any; ++k)
                any = f.mask[size_t(y) * W + k];
            rows[size_t(y) * W + x] = any ? 1 : 0;
        }
    });
    tbb::parallel_for(0, H, [&](int y) {
        for (int x = 0; x < W; ++x) {
            uint8_t any = 0;
            for (int k = std::max(0, y - r); k <= std::min(H - 1, y + r) && !any; ++k)
                any = rows[size_t(k) * W + x];
            f.lens_mask[size_t(y) * W + x] = any;
        }
    });
}

void
Renderer::camera_pass(
    DropletRenderResult& out, const ImageBuf& photo, OIIO::ROI roi, const ProgressFn& progress)
{
    CameraFrame f;
    f.W = m_width, f.H = m_height;
    const int W = f.W, H = f.H;
    const size_t n = size_t(W) * H;
    const ImageSpec& ps = photo.spec();
    f.nch = ps.nchannels;
    f.photo.resize(n * f.nch);
    photo.get_pixels(photo.roi(), OIIO::TypeFloat, f.photo.data());
    naug_pass(f, out.stats);
    f.aug = f.naug;

    m_tiles_x = (W + k_tile - 1) / k_tile;
    m_tiles_y = (H + k_tile - 1) / k_tile;
    footprint(f.mask);
    size_t traced = 0;
    for (uint8_t m : f.mask) {
        traced += m != 0;
        out.stats.camera_region_pixels += (m & k_fp_camera) != 0;
        out.stats.shadow_region_pixels += (m & (k_fp_camera | k_fp_shadow)) != 0;
    }
    out.stats.traced_pixels = traced;
    out.stats.traced_fraction = double(traced) / double(n);

    f.coverage.assign(n, 0.0f);
    f.shadow.assign(n, 0.0f);
    f.droplet_rgb.assign(n, V3f(0));
    f.caustic_rad.assign(n, V3f(0));
    f.droplet_id.assign(n, 0);
    f.sx = std::max(1, int(std::lround(std::sqrt(double(std::max(1, m_settings.spp))))));
    f.sy = (std::max(1, m_settings.spp) + f.sx - 1) / f.sx;
    f.spp = f.sx * f.sy;
    sky_grid_pass(f.grid, f.mask, out.stats);

    // Adaptive sampling: the first pass takes stratum (0, 0) of every 2×2 block
    // of strata; the rest follow only where the first pass disagrees.
    f.adaptive = m_settings.adaptive > 0 && f.sx >= 2 && f.sy >= 2;
    for (int s = 0; s < f.spp; ++s)
        ((s % f.sx) % 2 == 0 && (s / f.sx) % 2 == 0 ? f.first_pass : f.rest_pass).push_back(s);
    if (f.first_pass.size() > 64)
        f.first_pass.resize(0); // beyond 64 first-pass samples: plain sampling
    if (m_lens.enabled())
        prepare_lens(f, out.stats);

    // A region of interest: only its pixels are traced (image coordinates).
    const int x0 = roi.defined() ? std::max(0, roi.xbegin - ps.x) : 0;
    const int x1 = roi.defined() ? std::min(W, roi.xend - ps.x) : W;
    const int y0 = roi.defined() ? std::max(0, roi.ybegin - ps.y) : 0;
    const int y1 = roi.defined() ? std::min(H, roi.yend - ps.y) : H;
    std::atomic<size_t> rows_done { 0 }, rays { 0 };
    const size_t rows = size_t(std::max(0, y1 - y0));
    tbb::parallel_for(tbb::blocked_range<int>(y0, std::max(y0, y1), 1),
        [&](const tbb::blocked_range<int>& range) {
            for (int y = range.begin(); y != range.end(); ++y) {
                size_t row_rays = 0;
                for (int x = x0; x < x1; ++x)
                    PixelTracer(*this, f, x, y, row_rays).render();
                rays += row_rays;
                const size_t done = ++rows_done;
                if (progress && (done % 16 == 0 || done == rows))
                    progress(0.3 + 0.7 * double(done) / double(rows));
            }
        });
    out.stats.camera_rays = rays;
    write_images(out, f, ps);
}

// I_aug / I_naug with the photo's channels and windows, M, and the passes.
void
Renderer::write_images(DropletRenderResult& out, const CameraFrame& f, const ImageSpec& ps) const
{
    const int W = f.W, H = f.H, nch = f.nch;
    ImageSpec spec(W, H, nch, OIIO::TypeFloat);
    spec.x = ps.x, spec.y = ps.y;
    spec.full_x = ps.full_x, spec.full_y = ps.full_y;
    spec.full_width = ps.full_width, spec.full_height = ps.full_height;
    spec.channelnames = ps.channelnames;
    spec.alpha_channel = ps.alpha_channel;
    out.I_aug.reset(spec);
    out.I_naug.reset(spec);
    out.I_aug.set_pixels(out.I_aug.roi(), OIIO::TypeFloat, f.aug.data());
    out.I_naug.set_pixels(out.I_naug.roi(), OIIO::TypeFloat, f.naug.data());
    ImageSpec mspec(W, H, 1, OIIO::TypeFloat);
    mspec.x = ps.x, mspec.y = ps.y;
    mspec.channelnames = k_coverage_layout.channel_names();
    out.M.reset(mspec);
    out.M.set_pixels(out.M.roi(), OIIO::TypeFloat, f.coverage.data());
    if (!m_settings.make_passes)
        return;
    PassSources src;
    src.width = W, src.height = H, src.nch = nch;
    src.photo = f.photo.data(), src.aug = f.aug.data(), src.naug = f.naug.data();
    src.coverage = f.coverage.data();
    src.droplets = f.droplet_rgb.data();
    src.shadow = f.shadow.data();
    src.caustic = f.caustic_rad.data();
    src.droplet_id = f.droplet_id.data();
    out.passes = render_passes(src, ps);
    out.passes.specmod().attribute("dfx:droplet_ids", droplet_ids_json());
}

} // namespace dfx::render
