// SPDX-License-Identifier: Apache-2.0
#include "stroke_solve.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include <Eigen/Dense>
#include <OpenImageIO/imagebufalgo.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <dfx/parallel.h>

#include <dfx/camera.h>
#include <dfx/constants.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>
#include <dfx/shading.h>

#include "light_lsq.h"
#include "material_qp.h"
#include "sun_search.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace dfx {

namespace {

// Rec. 709 luminance weights, for the gauge's mean albedo.
constexpr const double (&k_luma)[3] = k_rec709_luminance;

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string
format(const char* fmt, ...)
{
    char buffer[1024];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(buffer, sizeof(buffer), fmt, args);
    va_end(args);
    return buffer;
}

std::string
rgb(const std::array<double, 3>& v)
{
    return format("(%.6g, %.6g, %.6g)", v[0], v[1], v[2]);
}

// All channels of an image as float, row-major.
std::vector<float>
read_all(const ImageBuf& buf)
{
    const OIIO::ImageSpec& s = buf.spec();
    std::vector<float> out(size_t(s.width) * s.height * s.nchannels);
    buf.get_pixels(buf.roi(), OIIO::TypeFloat, out.data());
    return out;
}

// The stroke pixels and everything per pixel the solve needs.
struct StrokeSet {
    int n = 0;
    std::vector<int> x, y, label, material; // label: the user's material number
    std::vector<V3d> normal, view;
    std::vector<double> sun_visible, sky; // s_p, C_p
    std::vector<std::array<double, 3>> photo;
    std::vector<double> smooth_weight; // m_p
    int nmaterials = 0;
    std::vector<int> material_label; // dense index -> label
};

struct Gauge {
    V3d mean_normal { 0, 0, 1 };
    double mean_C = k_pi;
};

// Per-channel scale α_c that puts (E, L, a) in the gauge (DESIGN.md §3 step 3):
// E_c ← α_c E_c, L_c ← α_c L_c, a_c ← a_c / α_c. `mean_albedo_c` is the mean albedo
// over all stroke pixels (or over the gauge region).
bool
gauge_scale(const StrokeSolveOptions& o, const Gauge& g, const V3d& sundir,
    const std::array<double, 3>& E, const std::array<double, 3>& L,
    const std::array<double, 3>& mean_albedo_c, std::array<double, 3>& alpha)
{
    alpha = { 1, 1, 1 };
    if (o.gauge == GaugeMode::Region) {
        // The region's mean albedo becomes known_albedo: ā_c/α_c = known_c.
        for (int c = 0; c < 3; ++c)
            if (mean_albedo_c[c] > 0)
                alpha[c] = mean_albedo_c[c] / o.known_albedo[c];
        return true;
    }
    // White balance: T_c = E_c·max(n̄·l,0) + C̄·L_c is neutral after scaling, α_c = t/T_c,
    // and the mean albedo luminance Σ w_c ā_c/α_c = mean_albedo fixes t.
    const double cos_bar = std::max(0.0, g.mean_normal.dot(sundir));
    std::array<double, 3> T;
    for (int c = 0; c < 3; ++c) {
        T[c] = E[c] * cos_bar + g.mean_C * L[c];
        if (!(T[c] > 0))
            return false;
    }
    double t = 0;
    for (int c = 0; c < 3; ++c)
        t += k_luma[c] * mean_albedo_c[c] * T[c];
    t /= o.mean_albedo;
    if (!(t > 0))
        return false;
    for (int c = 0; c < 3; ++c)
        alpha[c] = t / T[c];
    return true;
}

std::string
describe_active(const LightSolution& s)
{
    static const char* names[6]
        = { "E_B >= 0", "E_G >= E_B", "E_R >= E_G", "L_R >= 0", "L_G >= L_R", "L_B >= L_G" };
    std::string out;
    for (int i = 0; i < 6; ++i)
        if (s.active[i])
            out += (out.empty() ? "" : ", ") + std::string(names[i]);
    return out;
}

} // namespace

void
decode_stroke_label(float value, int& material, bool& shadow)
{
    material = 0;
    shadow = false;
    if (!std::isfinite(value))
        return;
    const long label = std::lround(double(value) * 255.0);
    if (label <= 0 || label > 255 || label == 128)
        return;
    if (label > 128) {
        material = int(label - 128);
        shadow = true;
    } else {
        material = int(label);
    }
}

V3d
sun_direction_from_angles(double azimuth_degrees, double elevation_degrees)
{
    const double az = azimuth_degrees * k_pi / 180.0, el = elevation_degrees * k_pi / 180.0;
    return V3d(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
}

bool
stroke_solve(ImageBuf& dst, const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& strokes,
    const StrokeSolveOptions& o, StrokeSolveResult& result, std::string& error,
    const ProgressFn& progress, int nthreads)
{
    result = StrokeSolveResult();
    auto fail = [&](std::string why) {
        error = std::move(why);
        return false;
    };
    auto report = [&](double f) {
        if (progress)
            progress(f);
    };

    // --- Inputs --------------------------------------------------------------------
    const ImageBuf* images[3] = { &photo, &proxy, &strokes };
    const char* roles[3] = { "photo", "proxy", "strokes" };
    for (int i = 0; i < 3; ++i)
        if (!images[i]->initialized() || images[i]->spec().width <= 0
            || images[i]->spec().height <= 0 || images[i]->spec().nchannels < 1)
            return fail(format("input %s is empty", roles[i]));
    const int W = photo.spec().width, H = photo.spec().height;
    for (int i = 1; i < 3; ++i)
        if (images[i]->spec().width != W || images[i]->spec().height != H)
            return fail(format("size mismatch: photo is %dx%d but %s is %dx%d", W, H, roles[i],
                images[i]->spec().width, images[i]->spec().height));
    if (photo.spec().nchannels < 3)
        return fail(format("photo has %d channel(s); R, G, B are needed", photo.spec().nchannels));
    std::array<int, 7> proxy_channel;
    {
        std::string why;
        if (!find_layout_channels(proxy.spec(), k_proxy_layout, proxy_channel, &why))
            return fail("proxy " + why);
    }
    if (o.sun_auto == false) {
        const V3d l = o.sundir;
        if (!std::isfinite(l.x) || !std::isfinite(l.y) || !std::isfinite(l.z) || l.length() < 1e-9)
            return fail("sun direction is not a finite non-zero vector");
    }
    if (!(o.mean_albedo > 0 && o.mean_albedo <= 1))
        return fail("mean_albedo must be in (0, 1]");
    if (o.gauge == GaugeMode::Region)
        for (double v : o.known_albedo)
            if (!(v > 0 && v <= 1))
                return fail("known_albedo must be three values in (0, 1]");

    const int pc = photo.spec().nchannels, xc = proxy.spec().nchannels,
              sc = strokes.spec().nchannels;
    const std::vector<float> photo_px = read_all(photo), proxy_px = read_all(proxy),
                             stroke_px = read_all(strokes);
    auto photo_at = [&](int x, int y, int c) { return photo_px[(size_t(y) * W + x) * pc + c]; };
    auto proxy_at = [&](int x, int y, int k) {
        return proxy_px[(size_t(y) * W + x) * xc + proxy_channel[k]];
    };

    // --- Stroke pixels ---------------------------------------------------------------
    StrokeSet set;
    std::vector<int> index_of(size_t(W) * H, -1);
    std::map<int, int> dense_of_label;
    long n_labelled = 0, n_off_proxy = 0, n_bad_photo = 0, n_nonunit = 0, n_label128 = 0;
    long n_bad_normal = 0;
    int first_bad_x = -1, first_bad_y = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float v = stroke_px[(size_t(y) * W + x) * sc];
            if (std::isfinite(v) && std::lround(double(v) * 255.0) == 128)
                ++n_label128;
            int material;
            bool shadow;
            decode_stroke_label(v, material, shadow);
            if (material == 0)
                continue;
            ++n_labelled;
            const float coverage = proxy_at(x, y, 6);
            if (!(coverage >= 0.999f)) { // silhouette or off the proxy: no usable normal
                ++n_off_proxy;
                continue;
            }
            V3d n(proxy_at(x, y, 0), proxy_at(x, y, 1), proxy_at(x, y, 2));
            const double len = n.length();
            if (!std::isfinite(len) || len < 1e-6) {
                if (n_bad_normal++ == 0)
                    first_bad_x = x, first_bad_y = y;
                continue;
            }
            if (std::abs(len - 1.0) > 1e-3)
                ++n_nonunit;
            n /= len;
            std::array<double, 3> I;
            bool finite = true;
            for (int c = 0; c < 3; ++c) {
                I[c] = photo_at(x, y, c);
                finite = finite && std::isfinite(I[c]);
            }
            if (!finite) {
                ++n_bad_photo;
                continue;
            }
            V3d P(proxy_at(x, y, 3), proxy_at(x, y, 4), proxy_at(x, y, 5));
            V3d view = -P;
            view = (std::isfinite(view.length()) && view.length() > 1e-12) ? view.normalized()
                                                                           : V3d(0, 0, 1);
            auto it = dense_of_label.find(material);
            if (it == dense_of_label.end()) {
                it = dense_of_label.emplace(material, int(dense_of_label.size())).first;
                set.material_label.push_back(material);
            }
            index_of[size_t(y) * W + x] = set.n++;
            set.x.push_back(x);
            set.y.push_back(y);
            set.label.push_back(material);
            set.material.push_back(it->second);
            set.normal.push_back(n);
            set.view.push_back(view);
            set.sun_visible.push_back(shadow ? 0.0 : 1.0);
            set.sky.push_back(sky_factor(o.sky_model, n));
            set.photo.push_back(I);
        }
    set.nmaterials = int(dense_of_label.size());
    if (n_label128)
        result.warnings.push_back(format("strokes: %ld pixel(s) have label 128, which is not a "
                                         "material (shadow labels are 129..255); ignored",
            n_label128));
    if (n_labelled == 0)
        return fail("strokes: no stroke pixels (every label is 0; labels are round(value*255), "
                    "see the operator help)");
    if (n_bad_normal)
        return fail(format("proxy: the normal N is NaN, Inf or zero at %ld stroke pixel(s) "
                           "(first at x=%d, y=%d)",
            n_bad_normal, first_bad_x, first_bad_y));
    if (n_off_proxy)
        result.warnings.push_back(format("strokes: %ld of %ld stroke pixel(s) lie outside the "
                                         "proxy or on its silhouette (A < 1) and were ignored",
            n_off_proxy, n_labelled));
    if (n_nonunit)
        result.warnings.push_back(format("proxy: %ld stroke pixel normal(s) were not unit length "
                                         "(| |N| - 1 | > 1e-3) and were renormalised",
            n_nonunit));
    if (n_bad_photo)
        result.warnings.push_back(format("photo: %ld stroke pixel(s) are NaN or Inf and were "
                                         "ignored",
            n_bad_photo));
    if (set.n == 0)
        return fail(format("strokes: none of the %ld stroke pixel(s) is usable (on the proxy "
                           "with A = 1 and a finite photo value)",
            n_labelled));
    if (o.gauge == GaugeMode::Region && !dense_of_label.count(o.gauge_label))
        return fail(format("gauge=region: no usable stroke pixel has the label %d", o.gauge_label));
    const int N = set.n;

    // m_p = 1 − 1/(1 + e^{−s(|∇I|² − c)}) on the photo's gradient (central differences,
    // summed over R, G, B; NaN neighbours count as no gradient).
    set.smooth_weight.resize(N);
    for (int p = 0; p < N; ++p) {
        const int x = set.x[p], y = set.y[p];
        double g2 = 0;
        for (int c = 0; c < 3; ++c) {
            const int x0 = std::max(0, x - 1), x1 = std::min(W - 1, x + 1);
            const int y0 = std::max(0, y - 1), y1 = std::min(H - 1, y + 1);
            double gx = (photo_at(x1, y, c) - photo_at(x0, y, c)) / std::max(1, x1 - x0);
            double gy = (photo_at(x, y1, c) - photo_at(x, y0, c)) / std::max(1, y1 - y0);
            if (!std::isfinite(gx))
                gx = 0;
            if (!std::isfinite(gy))
                gy = 0;
            g2 += gx * gx + gy * gy;
        }
        set.smooth_weight[p] = 1.0 - 1.0 / (1.0 + std::exp(-o.s * (g2 - o.c)));
    }
    // 4-neighbour pairs of the same material (the smoothness terms of eq. 3).
    std::vector<std::array<int, 2>> pairs;
    std::vector<double> weight_albedo, weight_specular;
    for (int p = 0; p < N; ++p) {
        const int x = set.x[p], y = set.y[p];
        const int right = x + 1 < W ? index_of[size_t(y) * W + x + 1] : -1;
        const int down = y + 1 < H ? index_of[size_t(y + 1) * W + x] : -1;
        for (int q : { right, down })
            if (q >= 0 && set.material[q] == set.material[p]) {
                pairs.push_back({ p, q });
                weight_albedo.push_back(
                    o.gamma1 * 0.5 * (set.smooth_weight[p] + set.smooth_weight[q]));
                weight_specular.push_back(o.gamma3);
            }
    }

    // Mean stroke normal, for the gauge and the sun-fraction prior.
    Gauge gauge;
    {
        V3d sum(0, 0, 0);
        for (const V3d& n : set.normal)
            sum += n;
        gauge.mean_normal = sum.length() > 1e-12 ? sum.normalized() : V3d(0, 0, 1);
        gauge.mean_C = sky_factor(o.sky_model, gauge.mean_normal);
    }
    report(0.02);

    // --- Sun direction ----------------------------------------------------------------
    V3d l = o.sundir;
    if (o.sun_auto) {
        SunSearchInput in;
        in.normal = &set.normal;
        in.sun_visible = &set.sun_visible;
        in.sky = &set.sky;
        in.photo = &set.photo;
        in.material = &set.material;
        in.nmaterials = set.nmaterials;
        SunSearchResult sr;
        std::string why;
        if (!estimate_sun_direction(in, sr, why, nthreads))
            return fail("sun=auto: " + why);
        l = sr.direction;
        result.sun_estimated = true;
        result.sun_uncertainty_degrees = sr.uncertainty_degrees;
        result.infos.push_back(format("sun=auto: direction (%.5f, %.5f, %.5f), azimuth %.2f deg, "
                                      "elevation %.2f deg, 95%% uncertainty %.2f deg "
                                      "(%d candidates, RMS residual %.4g)",
            l.x, l.y, l.z, sr.azimuth_degrees, sr.elevation_degrees, sr.uncertainty_degrees,
            sr.evaluations, sr.rms));
        if (sr.uncertainty_degrees > 10.0)
            result.warnings.push_back(format(
                "sun=auto: the sun direction is poorly constrained by these strokes "
                "(95%% uncertainty %.1f deg); give sundir= or strokes over more varied normals",
                sr.uncertainty_degrees));
        if (sr.on_horizon)
            result.warnings.push_back("sun=auto: the best direction lies on the horizon "
                                      "(the search covers the upper hemisphere only)");
    }
    l = l.normalized();
    result.sundir = l;
    if (l.y < 0)
        result.warnings.push_back(format("sun direction (%.3f, %.3f, %.3f) is below the horizon "
                                         "(world +Y up); continuing with it",
            l.x, l.y, l.z));
    report(0.1);

    // Per-pixel geometry for this sun: cos_p = max(n·l,0), spec_p = max(n·h,0)^α.
    std::vector<double> cosine(N), specular_lobe(N);
    long n_lit = 0;
    for (int p = 0; p < N; ++p) {
        cosine[p] = std::max(0.0, set.normal[p].dot(l));
        V3d h = l + set.view[p];
        h = h.length() > 1e-12 ? h.normalized() : set.normal[p];
        specular_lobe[p] = std::pow(std::max(0.0, set.normal[p].dot(h)), o.alpha);
        if (cosine[p] * set.sun_visible[p] > 0)
            ++n_lit;
    }

    // Separability of sun and sky: sin² of the angle between the columns x_p = cos_p·s_p
    // and y_p = C_p of the diffuse model (0 when they are proportional).
    {
        double sxx = 0, sxy = 0, syy = 0;
        for (int p = 0; p < N; ++p) {
            const double xv = cosine[p] * set.sun_visible[p], yv = set.sky[p];
            sxx += xv * xv, sxy += xv * yv, syy += yv * yv;
        }
        result.separability
            = (sxx > 0 && syy > 0) ? std::max(0.0, 1.0 - sxy * sxy / (sxx * syy)) : 0.0;
        result.separable = result.separability >= o.min_separability;
    }
    SunFractionPrior prior;
    if (!result.separable) {
        prior.enabled = true;
        prior.sun_fraction = o.sun_fraction;
        prior.mean_cos = std::max(0.0, gauge.mean_normal.dot(l));
        prior.mean_C = gauge.mean_C;
        result.warnings.push_back(format(
            "sun and sky are not separable from these strokes (%s; separability %.2e < %.2e): "
            "the sun-fraction prior sun_fraction=%.3g was used, so E_sun/L_env come from the "
            "prior, not the photo; add shadow-labelled strokes or strokes over varied normals",
            n_lit == 0 ? "no stroke pixel is lit by the sun"
                       : "the normals are too uniform and there are no shadow strokes",
            result.separability, o.min_separability, o.sun_fraction));
        if (n_lit == 0 || prior.mean_cos <= 0)
            prior.mean_cos = std::max(prior.mean_cos, 1e-3);
    }
    auto solve_lights
        = [&](const LightNormalEquations& ne, const WhiteBalanceConstraint& white_balance = {}) {
              SunFractionPrior pr = prior;
              if (pr.enabled) {
                  double data = 0;
                  for (int c = 0; c < 3; ++c)
                      data += ne.xx[c] + ne.yy[c];
                  const double row
                      = (1 - pr.sun_fraction) * pr.mean_cos * (1 - pr.sun_fraction) * pr.mean_cos
                      + pr.sun_fraction * pr.mean_C * pr.sun_fraction * pr.mean_C;
                  pr.weight2 = 1e-3 * data / 3.0 / std::max(row, 1e-300);
              }
              // Margin ε of the closed colour-order constraints: 1e-6 of the light scale.
              double photo_mean = 0;
              for (int c = 0; c < 3; ++c)
                  photo_mean += std::sqrt(std::max(0.0, ne.ii[c]) / N);
              const double margin = 1e-6 * k_pi * photo_mean / 3.0 / o.mean_albedo;
              return solve_lights_constrained(ne, pr, margin, white_balance);
          };

    // --- 1. Initialisation: diffuse model, one albedo per material (paper §4.3) ---------
    const int M = set.nmaterials;
    struct MaterialSums {
        // Columns x = cos·s, y = C, z = spec·s (see the model), and their products with I.
        double xx = 0, xy = 0, yy = 0, xz = 0, yz = 0, zz = 0, count = 0;
        std::array<double, 3> xi {}, yi {}, zi {}, ii {};
    };
    std::vector<MaterialSums> ms(M);
    for (int p = 0; p < N; ++p) {
        MaterialSums& s = ms[set.material[p]];
        const double xv = cosine[p] * set.sun_visible[p], yv = set.sky[p],
                     zv = specular_lobe[p] * set.sun_visible[p];
        s.xx += xv * xv, s.xy += xv * yv, s.yy += yv * yv, s.count += 1;
        s.xz += xv * zv, s.yz += yv * zv, s.zz += zv * zv;
        for (int c = 0; c < 3; ++c) {
            s.xi[c] += xv * set.photo[p][c];
            s.yi[c] += yv * set.photo[p][c];
            s.zi[c] += zv * set.photo[p][c];
            s.ii[c] += set.photo[p][c] * set.photo[p][c];
        }
    }
    const int gauge_material = o.gauge == GaugeMode::Region ? dense_of_label[o.gauge_label] : -1;
    std::vector<std::array<double, 3>> rho(M, { o.mean_albedo, o.mean_albedo, o.mean_albedo });
    std::vector<double> k_material(M, 0.0);
    std::array<double, 3> E {}, L {}, S {};
    LightSolution light;
    // Alternating least squares on the per-material model (one albedo and, with
    // `with_specular`, one specular k per material): lights by the constrained solve,
    // then each material in closed form, then the gauge. Every step uses sums per
    // material only, so an iteration costs O(materials).
    auto lights_from_materials = [&](bool with_specular) {
        LightNormalEquations ne;
        for (int m = 0; m < M; ++m)
            for (int c = 0; c < 3; ++c) {
                const double r = rho[m][c] * k_inv_pi, kz = with_specular ? k_material[m] : 0.0;
                if (o.free_specular_colour) { // X = ρx/π, Z = k z (S solved)
                    ne.xx[c] += r * r * ms[m].xx;
                    ne.xy[c] += r * r * ms[m].xy;
                    ne.xz[c] += r * kz * ms[m].xz;
                    ne.yz[c] += r * kz * ms[m].yz;
                    ne.zz[c] += kz * kz * ms[m].zz;
                    ne.xi[c] += r * ms[m].xi[c];
                    ne.zi[c] += kz * ms[m].zi[c];
                } else { // S = E: X = ρx/π + k z
                    ne.xx[c] += r * r * ms[m].xx + 2 * r * kz * ms[m].xz + kz * kz * ms[m].zz;
                    ne.xy[c] += r * r * ms[m].xy + r * kz * ms[m].yz;
                    ne.xi[c] += r * ms[m].xi[c] + kz * ms[m].zi[c];
                }
                ne.yy[c] += r * r * ms[m].yy;
                ne.yi[c] += r * ms[m].yi[c];
                ne.ii[c] += ms[m].ii[c];
            }
        return solve_lights(ne);
    };
    auto materials_from_lights = [&](bool with_specular) {
        for (int m = 0; m < M; ++m) {
            // Normal equations of I_pc ≈ ρ_c·A_pc + k·B_pc, A = (E x + L y)/π, B = S z.
            Eigen::Matrix4d nm = Eigen::Matrix4d::Zero();
            Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
            for (int c = 0; c < 3; ++c) {
                const double e = E[c], lv = L[c];
                nm(c, c) = (e * e * ms[m].xx + 2 * e * lv * ms[m].xy + lv * lv * ms[m].yy)
                    * k_inv_pi * k_inv_pi;
                rhs(c) = (e * ms[m].xi[c] + lv * ms[m].yi[c]) * k_inv_pi;
                if (with_specular) {
                    nm(c, 3) = nm(3, c) = S[c] * (e * ms[m].xz + lv * ms[m].yz) * k_inv_pi;
                    nm(3, 3) += S[c] * S[c] * ms[m].zz;
                    rhs(3) += S[c] * ms[m].zi[c];
                }
            }
            if (!with_specular || !(nm(3, 3) > 0)) {
                for (int c = 0; c < 3; ++c)
                    rho[m][c] = nm(c, c) > 0 ? std::clamp(rhs(c) / nm(c, c), 0.0, 1.0) : 0.0;
                continue;
            }
            Eigen::Vector4d x = nm.ldlt().solve(rhs);
            if (!x.allFinite())
                x.setZero();
            // Box [0,1]: clamp k, then the albedos given k (exact for one bound active).
            const double kk = std::clamp(x(3), 0.0, 1.0);
            k_material[m] = kk;
            for (int c = 0; c < 3; ++c)
                rho[m][c] = nm(c, c) > 0 ? std::clamp((rhs(c) - nm(c, 3) * kk) / nm(c, c), 0.0, 1.0)
                                         : 0.0;
        }
    };
    auto apply_gauge = [&](std::array<double, 3>& E_new, std::array<double, 3>& L_new) {
        std::array<double, 3> mean {};
        if (gauge_material >= 0)
            mean = rho[gauge_material];
        else
            for (int m = 0; m < M; ++m)
                for (int c = 0; c < 3; ++c)
                    mean[c] += rho[m][c] * ms[m].count / N;
        std::array<double, 3> alpha;
        if (gauge_scale(o, gauge, l, E_new, L_new, mean, alpha))
            for (int c = 0; c < 3; ++c) {
                E_new[c] *= alpha[c];
                L_new[c] *= alpha[c];
                for (int m = 0; m < M; ++m)
                    rho[m][c] = std::clamp(rho[m][c] / alpha[c], 0.0, 1.0);
            }
    };
    auto normalise_specular = [&](const std::array<double, 3>& S_solved, bool with_specular) {
        double lum_s = 0, lum_e = 0;
        for (int c = 0; c < 3; ++c)
            lum_s += k_luma[c] * S_solved[c], lum_e += k_luma[c] * E[c];
        if (o.free_specular_colour && with_specular && lum_s > 1e-12 * lum_e && lum_e > 0) {
            const double r = lum_e / lum_s;
            for (int c = 0; c < 3; ++c)
                S[c] = S_solved[c] * r;
            for (int m = 0; m < M; ++m)
                k_material[m] = std::clamp(k_material[m] / r, 0.0, 1.0);
        } else {
            S = E;
        }
    };
    bool first = true;
    for (bool with_specular : { false, true }) {
        for (int it = 0; it < 2000; ++it) {
            if (!first)
                materials_from_lights(with_specular);
            first = false;
            light = lights_from_materials(with_specular);
            if (!light.ok)
                return fail("the initial light solve failed (degenerate strokes)");
            std::array<double, 3> E_new = light.E, L_new = light.L;
            apply_gauge(E_new, L_new);
            double change = 0;
            for (int c = 0; c < 3; ++c)
                change += (E_new[c] - E[c]) * (E_new[c] - E[c])
                    + (L_new[c] - L[c]) * (L_new[c] - L[c]);
            E = E_new;
            L = L_new;
            normalise_specular(light.S, with_specular);
            if (it > 0 && change <= 1e-6 * o.threshold)
                break;
        }
        if (!with_specular) {
            result.E_init = E;
            result.L_init = L;
            result.infos.push_back("initialisation (paper §4.3: diffuse, one albedo per "
                                   "material, colour-order constraints): E_sun "
                + rgb(E) + ", L_env " + rgb(L));
        }
    }
    LightSolution init_light = light;
    result.infos.push_back("initialisation refined with one specular k per material: E_sun "
        + rgb(E) + ", L_env " + rgb(L));
    report(0.15);

    // --- 2. Algorithm 1: eq. 3 then eq. 4 until |ΔE|² + |ΔL|² ≤ T --------------------
    std::vector<std::array<double, 3>> albedo(N), previous(N);
    std::vector<double> k(N, 0.0);
    for (int p = 0; p < N; ++p) {
        albedo[p] = rho[set.material[p]];
        k[p] = k_material[set.material[p]];
    }
    MaterialProblem qp;
    qp.n = N;
    qp.A.resize(N);
    qp.B.resize(N);
    qp.I = set.photo;
    qp.gamma2 = o.gamma2;
    qp.laplacian_albedo = build_laplacian(N, pairs, weight_albedo);
    qp.laplacian_specular = build_laplacian(N, pairs, weight_specular);
    // The gauge as equalities inside the blocks (DESIGN.md §3 step 3): with
    // gauge=mean_albedo, Σ_p Σ_c w_c a_pc = N·mean_albedo in eq. 3 and a neutral
    // T_c = E_c·max(n̄·l,0) + C̄·L_c in eq. 4; with gauge=region, the region's mean
    // albedo per channel in eq. 3 (the lights are then free). Each block is then an
    // exact (eq. 4) or proximal (eq. 3, γ2) minimisation of the same objective over a
    // fixed feasible set, so the objective never increases.
    WhiteBalanceConstraint white_balance;
    if (gauge_material < 0) {
        white_balance.enabled = true;
        white_balance.mean_cos = std::max(0.0, gauge.mean_normal.dot(l));
        white_balance.mean_C = gauge.mean_C;
        AlbedoSumConstraint mean;
        mean.weight = { k_luma[0], k_luma[1], k_luma[2] };
        mean.target = double(N) * o.mean_albedo;
        qp.albedo_constraints.push_back(mean);
    } else {
        std::vector<int> region;
        for (int p = 0; p < N; ++p)
            if (set.material[p] == gauge_material)
                region.push_back(p);
        for (int c = 0; c < 3; ++c) {
            AlbedoSumConstraint known;
            known.pixels = region;
            known.weight[c] = 1.0;
            known.target = double(region.size()) * o.known_albedo[c];
            qp.albedo_constraints.push_back(known);
        }
    }
    // The objective Algorithm 1 descends (eq. 3 without its proximal term):
    // J = Σ_p Σ_c (model − I)² + Σ_(p,q) γ1·m_pq·|a_p − a_q|² + Σ_(p,q) γ3·(k_p − k_q)².
    auto objective = [&]() {
        double f = 0;
        for (int p = 0; p < N; ++p)
            for (int c = 0; c < 3; ++c) {
                const double model = albedo[p][c]
                        * (E[c] * cosine[p] * set.sun_visible[p] + set.sky[p] * L[c]) * k_inv_pi
                    + k[p] * specular_lobe[p] * set.sun_visible[p] * S[c];
                f += (model - set.photo[p][c]) * (model - set.photo[p][c]);
            }
        for (size_t i = 0; i < pairs.size(); ++i) {
            const int p = pairs[i][0], q = pairs[i][1];
            for (int c = 0; c < 3; ++c)
                f += weight_albedo[i] * (albedo[p][c] - albedo[q][c])
                    * (albedo[p][c] - albedo[q][c]);
            f += weight_specular[i] * (k[p] - k[q]) * (k[p] - k[q]);
        }
        return f;
    };
    long fista_total = 0;
    for (int it = 1; it <= o.max_iterations; ++it) {
        // eq. 3 with E_{i−1}, L_{i−1} and a_{i−1}.
        for (int p = 0; p < N; ++p)
            for (int c = 0; c < 3; ++c) {
                qp.A[p][c] = (E[c] * cosine[p] * set.sun_visible[p] + set.sky[p] * L[c]) * k_inv_pi;
                qp.B[p][c] = specular_lobe[p] * set.sun_visible[p] * S[c];
            }
        previous = albedo;
        const MaterialSolveStats st = solve_material_qp(
            qp, previous, albedo, k, o.fista_max_iterations, o.fista_tolerance, nthreads);
        fista_total += st.iterations;
        result.objective.push_back(objective());
        // eq. 4 with a_i, k_i: I ≈ E_c·(a cos s/π + k spec s) + L_c·(a C/π) (S = E), or
        // with specular_colour=free I − S_c·(k spec s) ≈ E_c·(a cos s/π) + L_c·(a C/π),
        // S as the initialisation found it (per material, where it is best determined;
        // per-pixel k with a free S over-fits noise).
        LightNormalEquations ne;
        for (int p = 0; p < N; ++p)
            for (int c = 0; c < 3; ++c) {
                const double xv = albedo[p][c] * cosine[p] * set.sun_visible[p] * k_inv_pi;
                const double yv = albedo[p][c] * set.sky[p] * k_inv_pi;
                const double zv = k[p] * specular_lobe[p] * set.sun_visible[p];
                if (o.free_specular_colour)
                    ne.add(c, xv, yv, set.photo[p][c] - zv * S[c]);
                else
                    ne.add(c, xv + zv, yv, set.photo[p][c]);
            }
        // The white-balance half of the gauge is an equality of this solve and the
        // mean-albedo half one of eq. 3, so no rescaling happens between the blocks.
        light = solve_lights(ne, white_balance);
        if (!light.ok)
            return fail(format("the light solve of iteration %d failed", it));
        double change = 0;
        for (int c = 0; c < 3; ++c)
            change += (light.E[c] - E[c]) * (light.E[c] - E[c])
                + (light.L[c] - L[c]) * (light.L[c] - L[c]);
        E = light.E;
        L = light.L;
        if (!o.free_specular_colour)
            S = E;
        result.objective.push_back(objective());
        result.iterations = it;
        result.last_change = change;
        report(0.15 + 0.8 * double(it) / o.max_iterations);
        if (change <= o.threshold) {
            result.converged = true;
            break;
        }
    }
    if (o.max_iterations == 0)
        result.converged = false;
    result.E_sun = E;
    result.L_env = L;
    result.S_spec = S;

    // Residual of eq. 1 over the stroke pixels.
    double sse = 0;
    for (int p = 0; p < N; ++p)
        for (int c = 0; c < 3; ++c) {
            const double model = albedo[p][c]
                    * (E[c] * cosine[p] * set.sun_visible[p] + set.sky[p] * L[c]) * k_inv_pi
                + k[p] * specular_lobe[p] * set.sun_visible[p] * S[c];
            sse += (model - set.photo[p][c]) * (model - set.photo[p][c]);
        }
    result.residual_rms = std::sqrt(sse / (3.0 * N));

    const LightSolution& final_light = o.max_iterations > 0 ? light : init_light;
    if (final_light.any_order_active() || final_light.active[0] || final_light.active[3]) {
        result.order_active = true;
        result.order_active_which = describe_active(final_light);
        result.warnings.push_back("a colour-order constraint is active at the optimum ("
            + result.order_active_which
            + "): the photo's colours disagree with the sun-warmer-than-"
              "sky prior, so the light colours are clamped to it");
    }
    if (!result.converged && o.max_iterations > 0)
        result.warnings.push_back(format("iteration cap reached: max_iterations=%d with "
                                         "|dE|^2+|dL|^2 = %.3g > threshold %.3g",
            o.max_iterations, result.last_change, o.threshold));
    result.infos.push_back(format("iterations %d (%s), eq. 3 FISTA sweeps %ld, last "
                                  "|dE|^2+|dL|^2 %.3g, RMS residual %.6g over %d stroke pixels, "
                                  "%d material(s)",
        result.iterations, result.converged ? "converged" : "cap", fista_total, result.last_change,
        result.residual_rms, N, M));
    result.infos.push_back("E_sun " + rgb(E) + ", L_env " + rgb(L) + ", specular colour " + rgb(S)
        + format(", sun direction (%.5f, %.5f, %.5f)", l.x, l.y, l.z));

    // --- Outputs ------------------------------------------------------------------------
    result.pixel_x = set.x;
    result.pixel_y = set.y;
    result.material = set.label;
    result.albedo.resize(N);
    result.specular.resize(N);
    for (int p = 0; p < N; ++p) {
        for (int c = 0; c < 3; ++c)
            result.albedo[p][c] = float(albedo[p][c]);
        result.specular[p] = float(k[p]);
    }

    OIIO::ImageSpec spec(W, H, 8, OIIO::TypeFloat);
    spec.x = photo.spec().x;
    spec.y = photo.spec().y;
    spec.full_x = photo.spec().full_x;
    spec.full_y = photo.spec().full_y;
    spec.full_width = photo.spec().full_width;
    spec.full_height = photo.spec().full_height;
    spec.channelnames = k_solve_layout.channel_names();
    copy_dfx_metadata(spec, proxy.spec());
    std::vector<float> out(size_t(W) * H * 8, 0.0f);
    // Albedo texture a = π·I / (E·max(n·l,0) + C·L) for every proxy pixel, clamped to
    // [0,1]; 0 off the proxy and where the photo or the normal is not finite.
    long n_texture_bad = 0;
    auto texture_rows = [&](int y0, int y1, long& bad) {
        for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
                float* o8 = &out[(size_t(y) * W + x) * 8];
                if (!(proxy_at(x, y, 6) > 0.0f))
                    continue;
                V3d n(proxy_at(x, y, 0), proxy_at(x, y, 1), proxy_at(x, y, 2));
                const double len = n.length();
                const int p = index_of[size_t(y) * W + x];
                bool finite = std::isfinite(len) && len > 1e-6;
                for (int c = 0; c < 3; ++c)
                    finite = finite && std::isfinite(photo_at(x, y, c));
                if (!finite) {
                    ++bad;
                    continue;
                }
                n /= len;
                // s = 1 everywhere, shadow strokes included: the renderer shades the proxy
                // with its own (geometric) shadows, so this reproduces the photo there.
                const double s_sun = 1.0;
                const double cos_l = std::max(0.0, n.dot(l)), C = sky_factor(o.sky_model, n);
                for (int c = 0; c < 3; ++c) {
                    const double shading = (E[c] * cos_l * s_sun + C * L[c]) * k_inv_pi;
                    const double a = shading > 1e-12 ? photo_at(x, y, c) / shading : 0.0;
                    o8[c] = float(std::clamp(a, 0.0, 1.0));
                }
                if (p >= 0) {
                    o8[3] = float(k[p]);
                    o8[4] = 1.0f;
                    for (int c = 0; c < 3; ++c)
                        o8[5 + c] = float(albedo[p][c]);
                }
            }
    };
    {
        std::vector<long> bad_rows(H, 0);
        auto body = [&] {
            tbb::parallel_for(tbb::blocked_range<int>(0, H), [&](const tbb::blocked_range<int>& r) {
                for (int y = r.begin(); y < r.end(); ++y)
                    texture_rows(y, y + 1, bad_rows[y]);
            });
        };
        run_with_threads(nthreads, body);
        for (long b : bad_rows)
            n_texture_bad += b;
    }
    if (n_texture_bad)
        result.warnings.push_back(format("albedo texture: %ld proxy pixel(s) with a NaN/Inf photo "
                                         "value or normal were set to 0",
            n_texture_bad));
    dst.reset(spec);
    dst.set_pixels(
        OIIO::ROI(spec.x, spec.x + W, spec.y, spec.y + H, 0, 1, 0, 8), OIIO::TypeFloat, out.data());
    OIIO::ImageSpec& ds = dst.specmod();
    set_float_array(ds, "dfx:Esun", { float(E[0]), float(E[1]), float(E[2]) });
    set_float_array(ds, "dfx:Lenv", { float(L[0]), float(L[1]), float(L[2]) });
    set_float_array(ds, "dfx:specular_colour", { float(S[0]), float(S[1]), float(S[2]) });
    set_float_array(ds, "dfx:sundir", { float(l.x), float(l.y), float(l.z) });
    ds.attribute("dfx:Cmodel", sky_model_name(o.sky_model));
    ds.attribute("dfx:iterations", result.iterations);
    ds.attribute("dfx:residual", float(result.residual_rms));
    ds.attribute("dfx:sun_uncertainty", float(result.sun_uncertainty_degrees));
    ds.attribute("dfx:gauge",
        o.gauge == GaugeMode::Region ? format("region label %d albedo %g,%g,%g", o.gauge_label,
            o.known_albedo[0], o.known_albedo[1], o.known_albedo[2])
                                     : format("mean_albedo %g, white-balanced", o.mean_albedo));
    report(1.0);
    return true;
}

} // namespace dfx
