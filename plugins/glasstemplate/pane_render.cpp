// SPDX-License-Identifier: Apache-2.0
#include "pane_render.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/constants.h>
#include <dfx/latlong.h>
#include <dfx/optics.h>

#include "droplet_pattern.h"

using Imath::V2d;
using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::ROI;

namespace dfx {
namespace glass {

namespace {

/// A float image in memory, sampled with pixel centres at (i + ½, j + ½) and
/// clamped to its edge.
struct Grid {
    const float* data = nullptr;
    int width = 0, height = 0, nchannels = 1;

    const float* pixel(int x, int y) const
    {
        x = std::clamp(x, 0, width - 1);
        y = std::clamp(y, 0, height - 1);
        return data + (size_t(y) * width + x) * nchannels;
    }
    /// Bilinear value of channel c at continuous position (u, v).
    double sample(double u, double v, int c = 0) const
    {
        const double x = u - 0.5, y = v - 0.5;
        const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
        const double fx = x - x0, fy = y - y0;
        const double a = pixel(x0, y0)[c], b = pixel(x0 + 1, y0)[c];
        const double d = pixel(x0, y0 + 1)[c], e = pixel(x0 + 1, y0 + 1)[c];
        return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * d + fx * e);
    }
};

/// The float pixels of `src` (copied when not local float).
std::vector<float>
float_pixels(const ImageBuf& src)
{
    const ImageSpec& s = src.spec();
    std::vector<float> px(size_t(s.width) * s.height * s.nchannels);
    src.get_pixels(ROI(s.x, s.x + s.width, s.y, s.y + s.height, 0, 1, 0, s.nchannels),
        OIIO::TypeFloat, px.data());
    return px;
}

double
smoothstep(double e0, double e1, double x)
{
    const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
    return t * t * (3 - 2 * t);
}

/// Everything one ray needs, shared read-only by all threads.
struct Tracer {
    Grid height, grad_u, grad_v, background, environment;
    double environment_yaw = 0;
    double max_height = 0;
    double cx = 0, cy = 0;
    PaneScene scene;
    struct Disc {
        V3d direction;
        Imath::V3f radiance;
        double cos_inner = 1, cos_outer = 1;
    };
    Disc lights[2];

    PaneSample trace(double px, double py) const
    {
        PaneSample out;
        const double f = scene.focal_pixels;
        const double H = max_height * (1.0 + 1e-6) + 1e-6;
        const double qx = px - cx, qy = py - cy;
        // Glass point under the ray at height η: c + (p − c)(1 − η/f).
        auto h_at = [&](double eta) {
            const double k = 1.0 - eta / f;
            return height.sample(cx + qx * k, cy + qy * k);
        };
        const double travel = std::hypot(qx, qy) * H / f; // uv path length, pixels
        const int steps = std::max(2, int(std::ceil(travel / 0.25)));
        double eta_above = H, eta_hit = -1;
        for (int k = 1; k <= steps; ++k) {
            const double eta = H * (1.0 - double(k) / steps);
            const double h = h_at(eta);
            if (eta - h <= 0.0) {
                if (h <= 1e-4) // reached the bare glass
                    break;
                double lo = eta, hi = eta_above; // F(lo) ≤ 0 < F(hi)
                for (int it = 0; it < 30; ++it) {
                    const double mid = 0.5 * (lo + hi);
                    (mid - h_at(mid) <= 0.0 ? lo : hi) = mid;
                }
                eta_hit = 0.5 * (lo + hi);
                break;
            }
            eta_above = eta;
        }
        if (eta_hit < 0)
            return out;
        out.hit = true;
        out.height = eta_hit;
        const double k = 1.0 - eta_hit / f;
        out.glass_uv = V2d(cx + qx * k, cy + qy * k);
        const double gu = grad_u.sample(out.glass_uv.x, out.glass_uv.y);
        const double gv = grad_v.sample(out.glass_uv.x, out.glass_uv.y);
        V3d n(-gu, gv, 1.0); // surface z = −f + h(u, v), y = −(v − c_y)
        n.normalize();
        out.normal = n;

        // 1. Air → water at the cap.
        const V3d d = V3d(qx, -qy, -f).normalized();
        const V3d hit_point = V3d(qx, -qy, -f) * k;
        const double cos_1 = std::max(0.0, -d.dot(n));
        out.reflectance_in = fresnel_dielectric(cos_1, 1.0, scene.ior);
        V3d t1;
        if (!refract(d, n, 1.0 / scene.ior, t1) || t1.z > -1e-9) {
            out.reflectance_out = 1.0;
            out.internal_direction = n;
            return out;
        }
        // 2. Straight to the base on the glass (z = −f), then through the
        //    thin parallel pane: water → air at the plane normal +Z.
        const V3d base = hit_point + t1 * (eta_hit / -t1.z);
        out.internal_direction = V3d(t1.x, t1.y, -t1.z);
        const V3d up(0, 0, 1);
        out.reflectance_out = fresnel_dielectric(-t1.z, scene.ior, 1.0);
        V3d t2;
        if (!refract(t1, up, scene.ior, t2) || t2.z > -1e-9) {
            out.reflectance_out = 1.0;
            return out;
        }
        // 3. The background plane z = −Z_b, projected back to pixels.
        const double z_b
            = f * (scene.glass_distance + scene.background_distance) / scene.glass_distance;
        const V3d b = base + t2 * ((z_b - f) / -t2.z);
        out.background_uv = V2d(cx + f * b.x / -b.z, cy - f * b.y / -b.z);
        return out;
    }

    /// The room's radiance towards `dir` (channel c): uniform, or the panorama.
    double room(const V3d& dir, int c) const
    {
        if (!environment.data)
            return scene.room_radiance[std::min(c, 2)];
        const Imath::V2d st = latlong_from_direction(dir.normalized(), environment_yaw);
        double u = st.x * environment.width;
        u -= environment.width * std::floor(u / environment.width); // wrap the seam
        return scene.environment_scale
            * environment.sample(
                u, st.y * environment.height, std::min(c, environment.nchannels - 1));
    }

    /// Radiance of a sample (channels as the background).
    void shade(const PaneSample& s, double px, double py, float* out) const
    {
        const int nch = background.nchannels;
        const V3d d = V3d(px - cx, -(py - cy), -scene.focal_pixels).normalized();
        const V3d r = reflect(d, s.normal);
        double weight[2];
        for (int k = 0; k < 2; ++k)
            weight[k]
                = smoothstep(lights[k].cos_outer, lights[k].cos_inner, r.dot(lights[k].direction));
        const bool through = s.reflectance_out < 1.0;
        for (int c = 0; c < nch; ++c) {
            const bool light = nch < 3 || c <= 2; // extra channels (alpha) get no light
            const double reflected = light
                ? room(r, c) + weight[0] * lights[0].radiance[std::min(c, 2)]
                    + weight[1] * lights[1].radiance[std::min(c, 2)]
                : 0.0;
            const double internal = light ? room(s.internal_direction, c) : 0.0;
            const double bg
                = through ? background.sample(s.background_uv.x, s.background_uv.y, c) : 0.0;
            const double transmitted
                = (1.0 - s.reflectance_out) * bg + s.reflectance_out * internal;
            out[c] = float(s.reflectance_in * reflected + (1.0 - s.reflectance_in) * transmitted);
        }
    }
};

Tracer
make_tracer(const std::vector<float>& h, const std::vector<float>& gu, const std::vector<float>& gv,
    const std::vector<float>& bg, int w, int hgt, int nch, float max_height, const PaneScene& scene)
{
    Tracer t;
    t.height = { h.data(), w, hgt, 1 };
    t.grad_u = { gu.data(), w, hgt, 1 };
    t.grad_v = { gv.data(), w, hgt, 1 };
    t.background = { bg.data(), w, hgt, nch };
    t.max_height = max_height;
    t.cx = scene.has_centre ? scene.centre_x : 0.5 * w;
    t.cy = scene.has_centre ? scene.centre_y : 0.5 * hgt;
    t.scene = scene;
    // Disc lights with a smooth edge between 0.7 and 1.3 of their radius.
    auto disc = [](const V3d& direction, const Imath::V3f& radiance, double radius_degrees) {
        Tracer::Disc d;
        d.direction = direction.normalized();
        d.radiance = radiance;
        const double radius = radius_degrees * k_pi / 180.0;
        d.cos_inner = std::cos(0.7 * radius);
        d.cos_outer = std::cos(1.3 * radius);
        return d;
    };
    t.lights[0] = disc(scene.key_direction, scene.key_radiance, scene.key_radius_degrees);
    t.lights[1] = disc(scene.fill_direction, scene.fill_radiance, scene.fill_radius_degrees);
    t.environment_yaw = scene.environment_yaw_degrees * k_pi / 180.0;
    return t;
}

void
gradients(
    const std::vector<float>& h, int w, int hgt, std::vector<float>& gu, std::vector<float>& gv)
{
    // Central differences ∂h/∂u, ∂h/∂v (one-sided at the frame edge).
    gu.assign(h.size(), 0.0f);
    gv.assign(h.size(), 0.0f);
    for (int y = 0; y < hgt; ++y)
        for (int x = 0; x < w; ++x) {
            const int xl = std::max(0, x - 1), xr = std::min(w - 1, x + 1);
            const int yt = std::max(0, y - 1), yb = std::min(hgt - 1, y + 1);
            const size_t p = size_t(y) * w + x;
            gu[p] = (xr > xl) ? (h[size_t(y) * w + xr] - h[size_t(y) * w + xl]) / float(xr - xl)
                              : 0.0f;
            gv[p] = (yb > yt) ? (h[size_t(yb) * w + x] - h[size_t(yt) * w + x]) / float(yb - yt)
                              : 0.0f;
        }
}

} // namespace

PaneSample
trace_pane_sample(
    const ImageBuf& height, float max_height, const PaneScene& scene, double px, double py)
{
    const int w = height.spec().width, hgt = height.spec().height;
    std::vector<float> h = float_pixels(height), gu, gv;
    gradients(h, w, hgt, gu, gv);
    std::vector<float> bg(1, 0.0f);
    Tracer t = make_tracer(h, gu, gv, bg, w, hgt, 1, max_height, scene);
    t.background = { bg.data(), 1, 1, 1 };
    return t.trace(px, py);
}

bool
render_pane(ImageBuf& final_image, ImageBuf& coverage, const ImageBuf& height,
    const ImageBuf& background, const ImageBuf& base, const PaneScene& scene,
    const std::function<void(double)>& progress, int nthreads)
{
    const int w = base.spec().width, hgt = base.spec().height, nch = base.spec().nchannels;
    std::vector<float> h = float_pixels(height), gu, gv;
    gradients(h, w, hgt, gu, gv);
    const std::vector<float> bg = float_pixels(background);
    float max_height = 0;
    for (float v : h)
        max_height = std::max(max_height, v);

    final_image.copy(base, OIIO::TypeFloat);
    ImageSpec cspec(w, hgt, 1, OIIO::TypeFloat);
    cspec.channelnames = { "droplet.A" };
    coverage.reset(cspec);
    OIIO::ImageBufAlgo::zero(coverage);
    if (max_height <= 0) {
        if (progress)
            progress(1.0);
        return true;
    }

    // Pixels a droplet can reach: its footprint on the glass, dilated by the
    // parallax bound max_h·|p − c|/f (largest at the frame corner) + 1 pixel
    // for the bilinear rim and the sub-pixel samples.
    const double corner = std::hypot(0.5 * w, 0.5 * hgt);
    const int reach = int(std::ceil(max_height * corner / scene.focal_pixels)) + 1;
    std::vector<uint8_t> traced(size_t(w) * hgt, 0);
    {
        // Separable max filter: rows, then columns.
        std::vector<uint8_t> rows(size_t(w) * hgt, 0);
        for (int y = 0; y < hgt; ++y)
            for (int x = 0; x < w; ++x)
                if (h[size_t(y) * w + x] > 0.0f)
                    for (int i = std::max(0, x - reach); i <= std::min(w - 1, x + reach); ++i)
                        rows[size_t(y) * w + i] = 1;
        for (int y = 0; y < hgt; ++y)
            for (int x = 0; x < w; ++x)
                if (rows[size_t(y) * w + x])
                    for (int j = std::max(0, y - reach); j <= std::min(hgt - 1, y + reach); ++j)
                        traced[size_t(j) * w + x] = 1;
    }

    Tracer tracer = make_tracer(h, gu, gv, bg, w, hgt, nch, max_height, scene);
    std::vector<float> env;
    if (scene.environment && scene.environment->initialized()) {
        env = float_pixels(*scene.environment);
        tracer.environment = { env.data(), scene.environment->spec().width,
            scene.environment->spec().height, scene.environment->spec().nchannels };
    }
    const int S = std::max(1, scene.samples_per_axis);
    float* out = static_cast<float*>(final_image.localpixels());
    float* cov = static_cast<float*>(coverage.localpixels());
    const int band = 32;
    for (int y0 = 0; y0 < hgt; y0 += band) {
        const ROI roi(0, w, y0, std::min(hgt, y0 + band));
        OIIO::ImageBufAlgo::parallel_image(roi, OIIO::paropt(nthreads), [&](ROI tile) {
            std::vector<float> sample(nch), sum(nch);
            for (int y = tile.ybegin; y < tile.yend; ++y)
                for (int x = tile.xbegin; x < tile.xend; ++x) {
                    const size_t p = size_t(y) * w + x;
                    if (!traced[p])
                        continue;
                    float* pixel = out + p * nch;
                    std::fill(sum.begin(), sum.end(), 0.0f);
                    int hits = 0;
                    for (int j = 0; j < S; ++j)
                        for (int i = 0; i < S; ++i) {
                            const uint64_t index = (uint64_t(p) * S + j) * S + i;
                            const double px
                                = x + (i + hash01(scene.seed, k_stream_subpixel_x, index)) / S;
                            const double py
                                = y + (j + hash01(scene.seed, k_stream_subpixel_y, index)) / S;
                            const PaneSample s = tracer.trace(px, py);
                            if (s.hit) {
                                tracer.shade(s, px, py, sample.data());
                                ++hits;
                            } else {
                                std::copy(pixel, pixel + nch, sample.begin());
                            }
                            for (int c = 0; c < nch; ++c)
                                sum[c] += sample[c];
                        }
                    if (hits == 0)
                        continue; // nothing reached this pixel: the base stays bit-exact
                    for (int c = 0; c < nch; ++c)
                        pixel[c] = sum[c] / float(S * S);
                    cov[p] = float(hits) / float(S * S);
                }
        });
        if (progress)
            progress(double(std::min(hgt, y0 + band)) / hgt);
    }
    return true;
}

} // namespace glass
} // namespace dfx
