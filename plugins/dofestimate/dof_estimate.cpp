// SPDX-License-Identifier: Apache-2.0
#include "dof_estimate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include <dfx/blur.h>
#include <dfx/camera.h>
#include <dfx/layouts.h>
#include <dfx/proxy_surface.h>
#include <dfx/statistics.h>

using OIIO::ImageBuf;

namespace dfx {

const ParamTable<DofEstimateSettings>&
dof_estimate_params()
{
    using S = DofEstimateSettings;
    static const auto table = ParamTable<S>()
                                  .add("sigma0", &S::sigma0,
                                      "re-blur Gaussian sigma in pixels (the known blur the "
                                      "gradient ratio compares against)",
                                      0.5, 5)
                                  .add("edge", &S::edge,
                                      "edge threshold: gradient per pixel over the mean luminance "
                                      "of the covered pixels",
                                      0.0, 10)
                                  .add("bins", &S::bins, "inverse-depth bins", 3, 100)
                                  .add("min_edges", &S::min_edges,
                                      "edge pixels a bin needs to take part in the fit", 1, 1000000)
                                  .add("sharp", &S::sharp,
                                      "pixels: a blur below this in every bin is a sharp photo "
                                      "(lens_aperture 0); also the least change of blur across "
                                      "the depth range that can constrain a fit",
                                      0.0, 10)
                                  .add("max_radius", &S::max_radius,
                                      "largest circle of confusion measured, pixels", 2, 100)
                                  .add("focus", &S::focus,
                                      "focus distance in metres along the view axis: fixed, only "
                                      "the aperture is fitted (unset: fitted)",
                                      1e-4, 1e6)
                                  .add("aperture", &S::aperture,
                                      "lens radius in metres: fixed, only the focus is fitted "
                                      "(unset: fitted)",
                                      0.0, 10);
    return table;
}

// ---------------------------------------------------------------------------
// Calibration: the gradient ratio of a disc-blurred step edge
// ---------------------------------------------------------------------------

namespace {

std::vector<double>
gaussian_kernel(double sigma, int& radius)
{
    // The kernel of core/src/blur.cpp: radius ⌈3σ⌉, normalised.
    radius = int(std::ceil(3.0 * sigma));
    std::vector<double> k(size_t(2 * radius + 1));
    double sum = 0;
    for (int i = -radius; i <= radius; ++i)
        sum += k[size_t(i + radius)] = std::exp(-0.5 * i * i / (sigma * sigma));
    for (double& v : k)
        v /= sum;
    return k;
}

// The line spread function of a uniform disc of radius r, integrated over
// pixel-wide bins centred on integers: ∫ sqrt(r² − x²)₊ dx over [k − ½, k + ½].
std::vector<double>
disc_lsf(double r, int& radius)
{
    radius = int(std::ceil(r + 0.5));
    std::vector<double> w(size_t(2 * radius + 1), 0.0);
    const int sub = 32;
    double sum = 0;
    for (int k = -radius; k <= radius; ++k) {
        double acc = 0;
        for (int s = 0; s < sub; ++s) {
            const double x = k - 0.5 + (s + 0.5) / sub;
            acc += std::sqrt(std::max(0.0, r * r - x * x));
        }
        sum += w[size_t(k + radius)] = acc;
    }
    if (!(sum > 0)) {
        std::fill(w.begin(), w.end(), 0.0);
        w[size_t(radius)] = 1.0;
        return w;
    }
    for (double& v : w)
        v /= sum;
    return w;
}

std::vector<double>
convolve_clamped(const std::vector<double>& s, const std::vector<double>& k, int radius)
{
    const int n = int(s.size());
    std::vector<double> out(s.size(), 0.0);
    for (int j = 0; j < n; ++j) {
        double acc = 0;
        for (int i = -radius; i <= radius; ++i)
            acc += k[size_t(i + radius)] * s[size_t(std::clamp(j + i, 0, n - 1))];
        out[size_t(j)] = acc;
    }
    return out;
}

/// R(r) on a grid of `step` pixels, made non-increasing, for inversion.
struct RatioTable {
    double step = 0.05;
    std::vector<double> ratio;

    RatioTable(double sigma0, double max_radius)
    {
        const int n = int(std::ceil(max_radius / step)) + 1;
        ratio.resize(size_t(n));
        for (int i = 0; i < n; ++i) {
            ratio[size_t(i)] = disc_gradient_ratio(i * step, sigma0);
            if (i > 0)
                ratio[size_t(i)] = std::min(ratio[size_t(i)], ratio[size_t(i - 1)]);
        }
    }
    /// The smallest radius whose ratio is R (0 above R(0), the table's end below it).
    double radius(double R) const
    {
        if (!(R < ratio.front()))
            return 0.0;
        if (!(R > ratio.back()))
            return step * double(ratio.size() - 1);
        const auto it = std::lower_bound(
            ratio.begin(), ratio.end(), R, [](double a, double b) { return a > b; });
        const size_t i = size_t(it - ratio.begin()); // ratio[i] <= R < ratio[i-1]
        const double r0 = ratio[i - 1], r1 = ratio[i];
        const double t = r0 > r1 ? (r0 - R) / (r0 - r1) : 0.0;
        return step * (double(i - 1) + t);
    }
};

} // namespace

double
disc_gradient_ratio(double radius, double sigma0)
{
    int gr = 0, lr = 0;
    const std::vector<double> g = gaussian_kernel(sigma0, gr);
    const std::vector<double> lsf = disc_lsf(std::max(0.0, radius), lr);
    const int n = 2 * (lr + gr + 4) + 1, centre = n / 2;
    const int offsets = 8;
    double sum = 0;
    for (int o = 0; o < offsets; ++o) {
        // Pixel j covers [j, j + 1]; the step (0 → 1) is at centre + e.
        const double e = double(o) / offsets;
        std::vector<double> s(static_cast<size_t>(n));
        for (int j = 0; j < n; ++j)
            s[size_t(j)] = std::clamp(double(j + 1) - (centre + e), 0.0, 1.0);
        const std::vector<double> b = convolve_clamped(s, lsf, lr);
        const std::vector<double> br = convolve_clamped(b, g, gr);
        double best = -1, at_best_r = 0;
        for (int j = 1; j + 1 < n; ++j) {
            const double d = std::abs(b[size_t(j + 1)] - b[size_t(j - 1)]) * 0.5;
            if (d > best) {
                best = d;
                at_best_r = std::abs(br[size_t(j + 1)] - br[size_t(j - 1)]) * 0.5;
            }
        }
        sum += best / at_best_r;
    }
    return sum / offsets;
}

// ---------------------------------------------------------------------------
// The thin-lens fit
// ---------------------------------------------------------------------------

namespace {

struct FitState {
    double uf = 0, K2 = 0, c02 = 0, cost = 0;
};

double
model(double K2, double c02, double u, double uf)
{
    return std::sqrt(std::max(0.0, K2 * (u - uf) * (u - uf) + c02));
}

double
cost_of(const std::vector<DofBin>& bins, double K2, double c02, double uf)
{
    double c = 0;
    for (const DofBin& b : bins) {
        const double e = b.radius - model(K2, c02, b.u, uf);
        c += double(b.edges) * e * e;
    }
    return c;
}

// For a fixed u_f: K² and c0² by weighted linear least squares on r², the
// weights n_i / (r_i² + ¼) making it close to least squares on r; both kept
// ≥ 0. A fixed K² (aperture given) leaves c0² alone to solve.
FitState
solve_linear(const std::vector<DofBin>& bins, double uf, std::optional<double> fixed_K2)
{
    double s00 = 0, s01 = 0, s11 = 0, b0 = 0, b1 = 0;
    for (const DofBin& b : bins) {
        const double w = double(b.edges) / (b.radius * b.radius + 0.25);
        const double x = (b.u - uf) * (b.u - uf), y = b.radius * b.radius;
        s00 += w * x * x, s01 += w * x, s11 += w, b0 += w * x * y, b1 += w * y;
    }
    FitState st;
    st.uf = uf;
    if (fixed_K2) {
        st.K2 = *fixed_K2;
        st.c02 = std::max(0.0, (b1 - st.K2 * s01) / s11);
    } else {
        const double det = s00 * s11 - s01 * s01;
        if (std::abs(det) > 1e-300) {
            st.K2 = (b0 * s11 - b1 * s01) / det;
            st.c02 = (s00 * b1 - s01 * b0) / det;
        }
        if (st.K2 < 0 || std::abs(det) <= 1e-300) {
            st.K2 = 0;
            st.c02 = b1 / s11;
        } else if (st.c02 < 0) {
            st.c02 = 0;
            st.K2 = s00 > 0 ? b0 / s00 : 0;
        }
    }
    st.cost = cost_of(bins, st.K2, st.c02, uf);
    return st;
}

} // namespace

DofFit
fit_thin_lens(const std::vector<DofBin>& bins, double focal_pixels, std::optional<double> focus,
    std::optional<double> aperture, bool* focus_at_limit)
{
    DofFit fit;
    if (focus_at_limit)
        *focus_at_limit = false;
    if (bins.empty() || !(focal_pixels > 0))
        return fit;
    std::optional<double> fixed_K2;
    if (aperture)
        fixed_K2 = std::pow(focal_pixels * *aperture, 2);
    double u_lo = bins.front().u, u_hi = bins.front().u;
    for (const DofBin& b : bins)
        u_lo = std::min(u_lo, b.u), u_hi = std::max(u_hi, b.u);
    const double span = std::max(u_hi - u_lo, 1e-6 * u_hi);
    FitState best;
    if (focus) {
        best = solve_linear(bins, 1.0 / *focus, fixed_K2);
    } else {
        // u_f searched from (nearly) infinity to 3 spans beyond the nearest bin.
        const double lo = std::max(1e-9, u_lo - 3 * span), hi = u_hi + 3 * span;
        const int n = 4000;
        best.cost = INFINITY;
        int best_i = 0;
        for (int i = 0; i <= n; ++i) {
            const FitState st = solve_linear(bins, lo + (hi - lo) * i / n, fixed_K2);
            if (st.cost < best.cost)
                best = st, best_i = i;
        }
        if (focus_at_limit)
            *focus_at_limit = best_i == 0 || best_i == n;
        // Gauss-Newton on (u_f, K², c0²) in r, from the search's best.
        std::array<double, 3> p = { best.uf, best.K2, best.c02 };
        for (int it = 0; it < 30; ++it) {
            double JtJ[3][3] = {}, Jtr[3] = {};
            for (const DofBin& b : bins) {
                const double m = std::max(1e-9, model(p[1], p[2], b.u, p[0]));
                const double du = b.u - p[0];
                // ∂m/∂u_f, ∂m/∂K², ∂m/∂c0² (K² held when the aperture is given).
                const double Jv[3]
                    = { -p[1] * du / m, fixed_K2 ? 0.0 : 0.5 * du * du / m, 0.5 / m };
                const double r = b.radius - m, w = double(b.edges);
                for (int a = 0; a < 3; ++a) {
                    Jtr[a] += w * Jv[a] * r;
                    for (int c = 0; c < 3; ++c)
                        JtJ[a][c] += w * Jv[a] * Jv[c];
                }
            }
            for (int a = 0; a < 3; ++a)
                JtJ[a][a] = JtJ[a][a] * 1.0001 + 1e-12;
            if (fixed_K2)
                JtJ[1][1] = 1, Jtr[1] = 0, JtJ[0][1] = JtJ[1][0] = JtJ[1][2] = JtJ[2][1] = 0;
            // 3×3 solve by Cramer's rule.
            auto det3 = [](double m[3][3]) {
                return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
            };
            const double D = det3(JtJ);
            if (!(std::abs(D) > 0))
                break;
            std::array<double, 3> step;
            for (int a = 0; a < 3; ++a) {
                double M[3][3];
                for (int r = 0; r < 3; ++r)
                    for (int c = 0; c < 3; ++c)
                        M[r][c] = c == a ? Jtr[r] : JtJ[r][c];
                step[size_t(a)] = det3(M) / D;
            }
            // Step halving until the cost falls (parameters kept in range).
            bool moved = false;
            for (double t = 1; t > 1e-4; t *= 0.5) {
                const double uf = std::max(1e-9, p[0] + t * step[0]);
                const double K2 = std::max(0.0, p[1] + t * step[1]);
                const double c02 = std::max(0.0, p[2] + t * step[2]);
                const double c = cost_of(bins, K2, c02, uf);
                if (c < best.cost) {
                    p = { uf, K2, c02 };
                    best = { uf, K2, c02, c };
                    moved = true;
                    break;
                }
            }
            if (!moved)
                break;
        }
    }
    double wsum = 0;
    for (const DofBin& b : bins)
        wsum += double(b.edges);
    fit.K = std::sqrt(best.K2);
    fit.floor = std::sqrt(best.c02);
    fit.focus = 1.0 / best.uf;
    fit.aperture = aperture ? *aperture : fit.K / focal_pixels;
    fit.residual = wsum > 0 ? std::sqrt(best.cost / wsum) : 0.0;
    fit.valid = true;
    return fit;
}

// ---------------------------------------------------------------------------
// The measurement
// ---------------------------------------------------------------------------

namespace {

// One measured edge pixel: its inverse depth u = 1/d (1/m) and its circle of
// confusion r (pixels).
struct EdgeSample {
    double u, r;
};

// The luminance Y that step 1 (dof_estimate.h) measures: Rec.709 weights on
// RGB, else the first channel; and its sum over the pixels the proxy covers
// fully (`ycount` of them). False with an error on `out` when the photo
// cannot be read or holds a non-finite value.
bool
photo_luminance(DofEstimateResult& out, const ImageBuf& photo, const ProxySurface& surface,
    std::vector<float>& Y, double& ysum, long& ycount)
{
    const int w = photo.spec().width, h = photo.spec().height;
    const int nch = photo.nchannels();
    std::vector<float> pix(size_t(w) * h * size_t(nch));
    if (!photo.get_pixels(photo.roi(), OIIO::TypeFloat, pix.data())) {
        out.errorfmt("DofEstimate: cannot read the photo: {}", photo.geterror());
        return false;
    }
    Y.assign(size_t(w) * h, 0.0f);
    ysum = 0;
    ycount = 0;
    for (size_t i = 0; i < Y.size(); ++i) {
        const float* p = &pix[i * size_t(nch)];
        const double y = nch >= 3 ? 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2] : p[0];
        if (!std::isfinite(y)) {
            out.errorfmt("DofEstimate: the photo has a non-finite value at pixel ({}, {})",
                long(i) % w, long(i) / w);
            return false;
        }
        Y[i] = float(y);
        if (surface.coverage(int(i % size_t(w)), int(i / size_t(w))) >= 0.999f)
            ysum += y, ++ycount;
    }
    return true;
}

// Step 1 (dof_estimate.h): the edge pixels of Y (w × h) on the covered proxy, each with its
// inverse depth and the blur radius its gradient ratio |∇Y| / |∇Y_r| gives
// (Yr: Y re-blurred by σ0).
std::vector<EdgeSample>
edge_samples(const std::vector<float>& Y, const std::vector<float>& Yr, int w, int h,
    const ProxySurface& surface, const DofEstimateSettings& settings, double threshold)
{
    const Camera& cam = surface.camera();
    const RatioTable table(settings.sigma0, settings.max_radius);
    auto at = [&](const std::vector<float>& f, int x, int y) { return f[size_t(y) * w + x]; };
    auto grad = [&](const std::vector<float>& f, int x, int y, double& gx, double& gy) {
        gx = 0.5 * (at(f, x + 1, y) - at(f, x - 1, y));
        gy = 0.5 * (at(f, x, y + 1) - at(f, x, y - 1));
    };
    // Measurements need the proxy (one smooth surface) over the re-blur's reach.
    const int margin = int(std::ceil(3 * settings.sigma0)) + 2;
    auto covered_window = [&](int x, int y) {
        for (int dy = -margin; dy <= margin; dy += margin)
            for (int dx = -margin; dx <= margin; dx += margin)
                if (surface.coverage(x + dx, y + dy) < 0.999f)
                    return false;
        return true;
    };
    std::vector<EdgeSample> samples;
    for (int y = margin; y < h - margin; ++y)
        for (int x = margin; x < w - margin; ++x) {
            double gx, gy;
            grad(Y, x, y, gx, gy);
            const double m = std::hypot(gx, gy);
            if (!(m > threshold) || !covered_window(x, y))
                continue;
            // Non-maximum suppression across the edge (8 directions).
            const int sx = std::abs(gx) > 0.3827 * m ? (gx > 0 ? 1 : -1) : 0;
            const int sy = std::abs(gy) > 0.3827 * m ? (gy > 0 ? 1 : -1) : 0;
            double ax, ay, bx, by;
            grad(Y, x + sx, y + sy, ax, ay);
            grad(Y, x - sx, y - sy, bx, by);
            if (m < std::hypot(ax, ay) || m <= std::hypot(bx, by))
                continue;
            double rx, ry;
            grad(Yr, x, y, rx, ry);
            // An edge survives the re-blur; an isolated noise maximum does not.
            const double mr = std::hypot(rx, ry);
            if (!(mr > threshold))
                continue;
            const Imath::V3d pc = apply(cam.camera_from_world, surface.position_at(x, y));
            const double depth = -pc.z;
            if (!(depth > 0))
                continue;
            samples.push_back({ 1.0 / depth, table.radius(m / mr) });
        }
    return samples;
}

// The lens metadata the renderer reads, on the proxy.
void
write_lens_metadata(ImageBuf& proxy, const DofFit& fit)
{
    OIIO::ImageSpec& spec = proxy.specmod();
    spec.attribute("dfx:focus_distance", float(fit.focus));
    spec.attribute("dfx:lens_aperture", float(fit.aperture));
    spec.attribute("dfx:dof_residual", float(fit.residual));
    spec.attribute("dfx:dof_floor", float(fit.floor));
}

// Step 2 (dof_estimate.h): the bins in inverse depth between the 2nd and 98th percentiles
// [u_lo, u_hi] of the samples' u, those with at least min_edges edges listed
// near to far on `out.bins` (median radius and its MAD). `us` is every
// sample's u, sorted.
void
depth_bins(DofEstimateResult& out, const std::vector<EdgeSample>& samples,
    const DofEstimateSettings& settings, std::vector<double>& us, double& u_lo, double& u_hi)
{
    us.resize(samples.size());
    for (size_t i = 0; i < samples.size(); ++i)
        us[i] = samples[i].u;
    std::sort(us.begin(), us.end());
    u_lo = us[size_t(0.02 * double(us.size() - 1))];
    u_hi = us[size_t(0.98 * double(us.size() - 1))];
    const int nb = settings.bins;
    std::vector<std::vector<double>> radii(static_cast<size_t>(nb));
    std::vector<double> usum(static_cast<size_t>(nb), 0.0);
    if (u_hi > u_lo)
        for (const EdgeSample& e : samples) {
            if (e.u < u_lo || e.u > u_hi)
                continue;
            const int b = std::min(nb - 1, int((e.u - u_lo) / (u_hi - u_lo) * nb));
            radii[size_t(b)].push_back(e.r);
            usum[size_t(b)] += e.u;
        }
    // Far to near in u is increasing; list the bins near to far.
    for (int b = nb - 1; b >= 0; --b) {
        const auto& rs = radii[size_t(b)];
        if (long(rs.size()) < settings.min_edges)
            continue;
        DofBin bin;
        bin.edges = long(rs.size());
        bin.u = usum[size_t(b)] / double(rs.size());
        bin.depth_near = 1.0 / (u_lo + (u_hi - u_lo) * (b + 1) / nb);
        bin.depth_far = 1.0 / (u_lo + (u_hi - u_lo) * b / nb);
        bin.radius = median(rs);
        std::vector<double> dev(rs.size());
        for (size_t i = 0; i < rs.size(); ++i)
            dev[i] = std::abs(rs[i] - bin.radius);
        bin.mad = median(dev);
        out.bins.push_back(bin);
        out.infofmt("DofEstimate: depth {:.3f}-{:.3f} m (1/d = {:.4f}): {} edges, circle of "
                    "confusion {:.2f} px (MAD {:.2f})",
            bin.depth_near, bin.depth_far, bin.u, bin.edges, bin.radius, bin.mad);
    }
}

} // namespace

// The measurement: steps 1 and 2 above, then the fit of step 3 (fit_thin_lens)
// unless focus and aperture are given or the photo is sharp.
bool
dof_estimate(DofEstimateResult& out, const ImageBuf& photo, const ImageBuf& proxy,
    const DofEstimateSettings& s, OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(out, roi,
            "DofEstimate: a region of interest is not supported (the fit "
            "uses every depth of the whole image)"))
        return false;
    if (!photo.initialized() || photo.nchannels() < 1) {
        out.error("DofEstimate: the photo (first input) is empty");
        return false;
    }
    if (!proxy.initialized()) {
        out.error("DofEstimate: the proxy (second input) is empty");
        return false;
    }
    ProxySurface surface;
    std::string why;
    if (!surface.init(proxy, &why)) {
        out.errorfmt("DofEstimate: {}", why);
        return false;
    }
    const int w = photo.spec().width, h = photo.spec().height;
    if (surface.width() != w || surface.height() != h) {
        out.errorfmt("DofEstimate: the photo is {}x{} but the proxy is {}x{}; they must be the "
                     "same size",
            w, h, surface.width(), surface.height());
        return false;
    }
    const Camera& cam = surface.camera();
    const DofEstimateSettings settings = s;

    std::vector<float> Y;
    double ysum = 0;
    long ycount = 0;
    if (!photo_luminance(out, photo, surface, Y, ysum, ycount))
        return false;
    if (ycount == 0) {
        out.warn("DofEstimate: the proxy covers no pixel; no lens metadata written");
        out.proxy = proxy;
        return true;
    }
    const double threshold = settings.edge * std::max(1e-6, ysum / double(ycount));
    std::vector<float> Yr = Y;
    gaussian_blur(Yr, w, h, settings.sigma0, nthreads);
    const std::vector<EdgeSample> samples = edge_samples(Y, Yr, w, h, surface, settings, threshold);
    out.edges = long(samples.size());
    out.proxy = proxy;
    out.infofmt("DofEstimate: {} edge pixels (threshold {:.4g} per pixel, sigma0 {} px)", out.edges,
        threshold, settings.sigma0);

    const bool both_given = settings.focus && settings.aperture;
    if (both_given) {
        out.fit.valid = true;
        out.fit.focus = *settings.focus;
        out.fit.aperture = *settings.aperture;
        out.fit.K = cam.focal_pixels * out.fit.aperture;
        out.infofmt("DofEstimate: focus {} m and aperture {} m given; nothing estimated",
            out.fit.focus, out.fit.aperture);
        write_lens_metadata(out.proxy, out.fit);
        return true;
    }
    const long min_total = 3L * settings.min_edges;
    if (out.edges < min_total) {
        out.warnfmt("DofEstimate: only {} edge pixels on the covered proxy (at least {} needed, "
                    "3 bins x min_edges={}): the photo's edges cannot constrain a depth-of-field "
                    "fit; no lens metadata written",
            out.edges, min_total, settings.min_edges);
        return true;
    }

    std::vector<double> us;
    double u_lo = 0, u_hi = 0;
    depth_bins(out, samples, settings, us, u_lo, u_hi);
    if (out.bins.size() < 3) {
        out.warnfmt("DofEstimate: the proxy's depth range ({:.3f}-{:.3f} m) gives {} bin{} with "
                    "at least min_edges={} edges, 3 are needed to fit focus and aperture; no "
                    "lens metadata written",
            u_hi > 0 ? 1.0 / u_hi : 0.0, u_lo > 0 ? 1.0 / u_lo : 0.0, out.bins.size(),
            out.bins.size() == 1 ? "" : "s", settings.min_edges);
        return true;
    }
    double r_max = 0;
    long nsum = 0;
    double rsum2 = 0;
    for (const DofBin& b : out.bins)
        r_max = std::max(r_max, b.radius), nsum += b.edges,
        rsum2 += double(b.edges) * b.radius * b.radius;

    // A sharp photo: no bin blurred by `sharp` pixels or more.
    if (r_max < settings.sharp && !settings.aperture) {
        DofFit& fit = out.fit;
        fit.valid = fit.sharp = true;
        fit.aperture = 0;
        fit.focus = settings.focus ? *settings.focus : 1.0 / median(us);
        fit.residual = std::sqrt(rsum2 / double(nsum));
        fit.floor = fit.residual;
        out.infofmt("DofEstimate: sharp at every depth (largest bin blur {:.2f} px < sharp={}): "
                    "lens_aperture 0 (a pinhole), focus_distance {:.3f} m (the median edge depth)",
            r_max, settings.sharp, fit.focus);
        write_lens_metadata(out.proxy, fit);
        return true;
    }

    bool at_limit = false;
    const DofFit fit
        = fit_thin_lens(out.bins, cam.focal_pixels, settings.focus, settings.aperture, &at_limit);
    out.infofmt("DofEstimate: fit r = sqrt(K^2 (1/d - 1/d_f)^2 + c0^2): K = {:.4g} px m, d_f = "
                "{:.4f} m, c0 = {:.3f} px, rms residual {:.3f} px; lens radius A = K / {:.1f} px = "
                "{:.5g} m",
        fit.K, fit.focus, fit.floor, fit.residual, cam.focal_pixels, fit.aperture);
    const double u_near = out.bins.front().u, u_far = out.bins.back().u;
    const double spread = fit.K * (u_near - u_far);
    if (!settings.focus && !settings.aperture && spread < settings.sharp) {
        out.warnfmt("DofEstimate: the blur hardly changes with depth (K (1/d_near - 1/d_far) = "
                    "{:.2f} px < sharp={} px over {:.3f}-{:.3f} m, blur {:.2f} px): focus and "
                    "aperture cannot be told apart; no lens metadata written",
            spread, settings.sharp, 1.0 / u_near, 1.0 / u_far, r_max);
        return true;
    }
    if (at_limit) {
        out.warnfmt("DofEstimate: the best focus lies at the edge of the searched range "
                    "({:.4g} m): the depth range {:.3f}-{:.3f} m does not constrain it; no lens "
                    "metadata written",
            fit.focus, 1.0 / u_near, 1.0 / u_far);
        return true;
    }
    if (!(fit.focus > 0) || !std::isfinite(fit.focus) || !std::isfinite(fit.aperture)) {
        out.warn("DofEstimate: the fit did not converge; no lens metadata written");
        return true;
    }
    out.fit = fit;
    write_lens_metadata(out.proxy, fit);
    return true;
}

DofEstimateResult
dof_estimate(const ImageBuf& photo, const ImageBuf& proxy, const DofEstimateSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    DofEstimateResult result;
    dof_estimate(result, photo, proxy, settings, roi, nthreads);
    return result;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
DofEstimateOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "DofEstimate";
        d.verb = "dofestimate";
        d.help = "Estimate the photo's depth of field (thin-lens focus and aperture) along the "
                 "proxy's depth";
        d.description
            = "Per edge pixel of the photo's luminance Y, the re-blur gradient ratio\n"
              "R = |grad Y| / |grad (G_sigma0 * Y)| gives the radius r of the uniform disc\n"
              "that blurred it (a table of the 1-D disc-blurred step, plugins/dofestimate/\n"
              "README.md). Edges are binned by inverse depth u = 1/d (d along the view axis,\n"
              "from the proxy's P and camera); per bin the median r is fitted by\n"
              "    r = sqrt(K^2 (u - 1/d_f)^2 + c0^2),   K = focal_pixels * A\n"
              "(the circle of confusion of core/include/dfx/camera.h with an in-focus floor).\n"
              "Output: the proxy with dfx:focus_distance (d_f, metres), dfx:lens_aperture\n"
              "(lens radius A, metres), dfx:dof_residual (rms, px) and dfx:dof_floor (c0, px).\n"
              "A photo sharp at every depth gets lens_aperture 0. When the depth range or the\n"
              "edges cannot constrain the fit, a warning says why and the proxy passes\n"
              "through without lens metadata. focus= or aperture= fix that quantity.\n"
              "Stack: photo proxy --dofestimate   (pops both, pushes the proxy)";
        d.inputs = { { "photo", PortKind::Colour, "the photo, scene-linear" },
            { "proxy", PortKind::Data, "PROXY image (N.X N.Y N.Z P.X P.Y P.Z A + dfx:hfov...)" } };
        d.outputs = { { "proxy", PortKind::Data, "the proxy with the lens metadata" } };
        d.params = dof_estimate_params().declarations();
        return d;
    }();
    return d;
}

bool
DofEstimateOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    DofEstimateSettings settings;
    if (!dof_estimate_params().parse(params, settings, ctx))
        return false;
    DofEstimateResult result
        = dof_estimate(*inputs[0].image, *inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    if (!result.fit.valid) {
        outputs = { inputs[1] }; // nothing learnt: the proxy item itself
        return true;
    }
    outputs = { Item::data(std::move(result.proxy), "dofestimate") };
    return true;
}

} // namespace dfx
