// SPDX-License-Identifier: Apache-2.0
#include "sh_rescale.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/parallel.h>
#include <OpenImageIO/simd.h>

#include <dfx/constants.h>
#include <dfx/latlong.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>
#include <dfx/sh9.h>
#include <dfx/shading.h>

using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

namespace {

const ImageBuf&
as_float_local(const ImageBuf& src, ImageBuf& tmp)
{
    if (src.spec().format == OIIO::TypeFloat && src.localpixels())
        return src;
    tmp.copy(src, OIIO::TypeFloat);
    return tmp;
}

double
luminance(const float* p)
{
    return k_rec709_luminance[0] * p[0] + k_rec709_luminance[1] * p[1]
        + k_rec709_luminance[2] * p[2];
}

// The panorama as the three passes of sh_project read it, and the sun disc
// they leave out (docs/design.md §7).
struct PanoramaView {
    const float* pixels = nullptr;
    int W = 0, H = 0, nch = 0;
    Sh9Columns columns;
    int last = 0, nblocks = 0; ///< texels [0, last) go by blocks; blocks per row
    double cos_exclude = 2.0, exclude_radius = 0; ///< no disc: cos 2 (nothing inside)
    V3d sun { 0, 1, 0 };

    const float* row(int i) const { return pixels + size_t(i) * W * nch; }
    // Can the sun disc reach this row? (latitude band test, half a row of slack)
    bool maybe_sun(const Sh9Row& g) const
    {
        const double row_lat = std::asin(std::clamp(g.y, -1.0, 1.0));
        const double sun_lat = std::asin(std::clamp(sun.y, -1.0, 1.0));
        return cos_exclude <= 1.0 && std::abs(row_lat - sun_lat) <= exclude_radius + k_pi / H;
    }
    bool in_disc(const Sh9Row& g, int j) const
    {
        return g.c * columns.ex[j] * sun.x + g.y * sun.y + g.c * columns.ez[j] * sun.z
            >= cos_exclude;
    }
    // The exact (double) row sum over the texels `keep(j)` accepts (rows the
    // sun disc can reach).
    template <class Keep> void slow_row(int i, Sh9RowSums& s, Keep keep) const
    {
        const float* r = row(i);
        for (int j = 0; j < W; ++j)
            if (keep(j))
                sh9_add_texel(s, r + size_t(j) * nch, columns, j, 1.0);
    }
};

// Pass 1: every texel (but the sun disc) per row, with the row's luminance
// integral and a luminance bound per block of k_sh9_block texels, so that the
// light extraction visits only blocks that can hold a light.
struct RowProjection {
    std::vector<std::array<double, 27>> coeffs;
    std::vector<Sh9RowSums> sums;
    std::vector<long> excluded;
    std::vector<double> lum, omega, bound;
    std::vector<float> block_bound; ///< H × nblocks
};

void
project_rows(const PanoramaView& view, const OIIO::paropt& par, RowProjection& rp)
{
    const int H = view.H, W = view.W, nblocks = view.nblocks;
    rp.coeffs.resize(H);
    rp.sums.assign(H, Sh9RowSums());
    rp.excluded.assign(H, 0);
    rp.lum.assign(H, 0.0), rp.omega.assign(H, 0.0), rp.bound.assign(H, 0.0);
    rp.block_bound.assign(size_t(H) * nblocks, 0.0f);
    OIIO::parallel_for(
        int64_t(0), int64_t(H),
        [&](int64_t i64) {
            const int i = int(i64);
            const Sh9Row g = sh9_row(i, W, H);
            Sh9RowSums& s = rp.sums[i];
            const float* row = view.row(i);
            float* bb = rp.block_bound.data() + size_t(i) * nblocks;
            if (!view.maybe_sun(g)) {
                sh9_row_sums(row, W, view.nch, view.columns, s, bb);
            } else {
                view.slow_row(i, s, [&](int j) {
                    if (view.in_disc(g, j)) {
                        ++rp.excluded[i];
                        return false;
                    }
                    const int b = std::min(j / k_sh9_block, nblocks - 1);
                    bb[b] = std::max(bb[b], float(luminance(row + size_t(j) * view.nch)));
                    return true;
                });
            }
            sh9_row_coefficients(g, s, rp.coeffs[i]);
            rp.lum[i] = (k_rec709_luminance[0] * s.s[0][0] + k_rec709_luminance[1] * s.s[0][1]
                            + k_rec709_luminance[2] * s.s[0][2])
                * g.dw;
            rp.omega[i] = double(W - rp.excluded[i]) * g.dw;
            rp.bound[i] = *std::max_element(bb, bb + nblocks);
        },
        par);
}

// Σ of the rows' coefficients, in row order: deterministic whatever the
// thread count.
Sh9
sum_rows(const std::vector<std::array<double, 27>>& rows)
{
    Sh9 sum = sh9_zero();
    for (const auto& r : rows)
        for (int k = 0; k < 9; ++k)
            sum[k] += V3d(r[k * 3], r[k * 3 + 1], r[k * 3 + 2]);
    return sum;
}

// Pass 2: the bright texels (outside the sun disc) of the candidate rows,
// accumulated per grid cell of B×B texels.
struct Cell {
    long key = 0;
    V3d lum_dir = V3d(0.0); // Σ lum ΔΩ ω
    V3d flux[3] = { V3d(0.0), V3d(0.0), V3d(0.0) }; // Σ L_c ΔΩ ω per channel
    double lum_power = 0; // Σ lum ΔΩ (ranking)
    long texels = 0;
    double raw[3][3] = {}; // within one row: Σ L_c cx, Σ L_c, Σ L_c cz per channel c
};

struct BrightRows {
    std::vector<int> rows; ///< candidate rows: their block bound exceeds the threshold
    std::vector<std::vector<Cell>> cells; ///< per candidate row, in column order
    std::vector<std::vector<int>> columns; ///< per candidate row, bright columns, increasing
};

BrightRows
find_bright_texels(
    const PanoramaView& view, const RowProjection& rp, double thr, int B, const OIIO::paropt& par)
{
    const int W = view.W, H = view.H, nblocks = view.nblocks;
    const long cell_cols = (W + B - 1) / B;
    BrightRows bright;
    for (int i = 0; i < H; ++i)
        if (rp.bound[i] > thr)
            bright.rows.push_back(i);
    bright.cells.resize(bright.rows.size());
    bright.columns.resize(bright.rows.size());
    std::vector<long> col_cell(W);
    for (int j = 0; j < W; ++j)
        col_cell[j] = j / B;
    OIIO::parallel_for(
        int64_t(0), int64_t(bright.rows.size()),
        [&](int64_t r) {
            const int i = bright.rows[r];
            const Sh9Row g = sh9_row(i, W, H);
            const bool maybe_sun = view.maybe_sun(g);
            const float* row = view.row(i);
            const float* bb = rp.block_bound.data() + size_t(i) * nblocks;
            std::vector<Cell>& cells = bright.cells[r];
            const long cell_row = long(i / B) * cell_cols;
            for (int b = 0; b < nblocks; ++b) {
                if (!(bb[b] > thr))
                    continue;
                const int j1 = b == nblocks - 1 ? W : (b + 1) * k_sh9_block;
                for (int j = b * k_sh9_block; j < j1; ++j) {
                    const float* p = row + size_t(j) * view.nch;
                    const double lum = luminance(p);
                    if (!(lum > thr) || (maybe_sun && view.in_disc(g, j)))
                        continue;
                    bright.columns[r].push_back(j);
                    const long key = cell_row + col_cell[j];
                    if (cells.empty() || cells.back().key != key) {
                        cells.emplace_back();
                        cells.back().key = key;
                    }
                    Cell& cell = cells.back();
                    for (int ch = 0; ch < 3; ++ch) {
                        const double v = p[ch];
                        cell.raw[ch][0] += v * view.columns.cx[j], cell.raw[ch][1] += v,
                            cell.raw[ch][2] += v * view.columns.cz[j];
                    }
                    ++cell.texels;
                }
            }
            // The texel centres are (c·cx_j, y, c·cz_j) on this row, ΔΩ the
            // row's: the cell's sums from the raw ones; luminance is linear.
            for (Cell& cell : cells) {
                for (int ch = 0; ch < 3; ++ch) {
                    cell.flux[ch] = g.dw
                        * V3d(g.c * cell.raw[ch][0], g.y * cell.raw[ch][1], g.c * cell.raw[ch][2]);
                    cell.lum_dir += k_rec709_luminance[ch] * cell.flux[ch];
                    cell.lum_power += k_rec709_luminance[ch] * g.dw * cell.raw[ch][1];
                }
            }
        },
        par);
    return bright;
}

// Merge the rows' cells in order (deterministic) and keep the `max_lights`
// most powerful, in key order; `dropped` counts the others.
std::vector<Cell>
strongest_cells(const BrightRows& bright, int max_lights, long& dropped)
{
    std::map<long, Cell> merged;
    for (const std::vector<Cell>& cells : bright.cells)
        for (const Cell& c : cells) {
            Cell& m = merged[c.key];
            m.key = c.key;
            m.lum_dir += c.lum_dir;
            for (int ch = 0; ch < 3; ++ch)
                m.flux[ch] += c.flux[ch];
            m.lum_power += c.lum_power;
            m.texels += c.texels;
        }
    std::vector<Cell> cells;
    for (const auto& kv : merged)
        cells.push_back(kv.second);
    dropped = 0;
    const size_t cap = size_t(std::max(1, max_lights));
    if (cells.size() > cap) {
        std::sort(cells.begin(), cells.end(), [](const Cell& a, const Cell& b) {
            return a.lum_power != b.lum_power ? a.lum_power > b.lum_power : a.key < b.key;
        });
        dropped = long(cells.size() - cap);
        cells.resize(cap);
        std::sort(
            cells.begin(), cells.end(), [](const Cell& a, const Cell& b) { return a.key < b.key; });
    }
    return cells;
}

// Pass 3: the residual rows, without the texels of the kept cells. A row the
// sun disc can reach is re-summed in double; any other row keeps its pass-1
// sums minus, for each block holding a light texel, that block's float sums
// (recomputed bit for bit by sh9_block_sums) plus the same block's sums with
// the light texels zeroed; so the rest keeps its exact rounding.
void
residual_rows(const PanoramaView& view, RowProjection& rp, const BrightRows& bright,
    const std::vector<long>& kept, const OIIO::paropt& par)
{
    const int W = view.W, H = view.H, nch = view.nch, last = view.last;
    auto is_kept = [&](long key) { return std::binary_search(kept.begin(), kept.end(), key); };
    OIIO::parallel_for(
        int64_t(0), int64_t(bright.rows.size()),
        [&](int64_t r) {
            const int i = bright.rows[r];
            // The row's bright texels come cell after cell (cells in column
            // order, columns likewise): one lookup per cell.
            std::vector<int> taken;
            size_t t0 = 0;
            for (const Cell& c : bright.cells[r]) {
                if (is_kept(c.key))
                    taken.insert(taken.end(), bright.columns[r].begin() + t0,
                        bright.columns[r].begin() + t0 + c.texels);
                t0 += size_t(c.texels);
            }
            if (taken.empty())
                return;
            const Sh9Row g = sh9_row(i, W, H);
            const float* row = view.row(i);
            Sh9RowSums s;
            if (view.maybe_sun(g)) {
                view.slow_row(i, s, [&](int j) {
                    return !view.in_disc(g, j)
                        && !std::binary_search(taken.begin(), taken.end(), j);
                });
            } else {
                s = rp.sums[i];
                std::vector<float> copy(size_t(k_sh9_block + 1) * nch);
                const float* wts = view.columns.weights.data();
                for (size_t t = 0; t < taken.size();) {
                    const int j = taken[t];
                    if (j >= last) { // the double-summed last texel
                        sh9_add_texel(s, row + size_t(j) * nch, view.columns, j, -1.0);
                        ++t;
                        continue;
                    }
                    const int b = j / k_sh9_block, j0 = b * k_sh9_block;
                    const int j1 = std::min(last, j0 + k_sh9_block);
                    OIIO::simd::vfloat4 acc[5], amax;
                    sh9_block_sums(row, nch, j0, j1, wts, acc, amax);
                    sh9_add_block(s, acc, -1.0);
                    // The block's texels (and the next texel's first value, read
                    // as the ignored 4th lane) with the light texels zeroed; the
                    // copy starts at texel j0, so do the weights passed.
                    const size_t n = size_t(std::min(W, j1 + 1) - j0) * nch;
                    std::copy(row + size_t(j0) * nch, row + size_t(j0) * nch + n, copy.begin());
                    for (; t < taken.size() && taken[t] < j1; ++t)
                        std::fill_n(copy.data() + size_t(taken[t] - j0) * nch, 3, 0.0f);
                    sh9_block_sums(copy.data(), nch, 0, j1 - j0, wts + size_t(j0) * 4, acc, amax);
                    sh9_add_block(s, acc, 1.0);
                }
            }
            sh9_row_coefficients(g, s, rp.coeffs[i]);
        },
        par);
}

} // namespace

bool
sh_project(const ImageBuf& panorama, ShProjection& out, std::string* error, const V3d& exclude_dir,
    double exclude_radius, int nthreads, const LightExtraction& extraction)
{
    const OIIO::ImageSpec& spec = panorama.spec();
    const int W = spec.width, H = spec.height;
    if (W <= 0 || H <= 0 || W != 2 * H || spec.nchannels < 3) {
        if (error)
            *error = "panorama is " + std::to_string(W) + "x" + std::to_string(H) + " with "
                + std::to_string(spec.nchannels)
                + " channels; a lat-long map must be 2:1 with at least 3 channels";
        return false;
    }
    ImageBuf tmp;
    const ImageBuf& pano = as_float_local(panorama, tmp);
    PanoramaView view;
    view.pixels = static_cast<const float*>(pano.localpixels());
    view.W = W, view.H = H, view.nch = spec.nchannels;
    view.columns = sh9_columns(W);
    view.last = view.nch == 3 ? W - 1 : W;
    view.nblocks = sh9_block_count(W, view.nch);
    view.cos_exclude = exclude_radius > 0 ? std::cos(exclude_radius) : 2.0;
    view.sun = exclude_radius > 0 ? exclude_dir.normalized() : V3d(0, 1, 0);
    view.exclude_radius = exclude_radius;
    // Rows are tasks however few there are (OIIO's default keeps a range of
    // fewer than 1024 items on one thread: a 1024×512 map, the light rows).
    OIIO::paropt par(nthreads);
    par.minitems(1);

    // 1. The projection of every texel but the sun disc.
    RowProjection rp;
    project_rows(view, par, rp);
    long count = 0;
    double lum_total = 0, omega_total = 0;
    for (int i = 0; i < H; ++i) {
        count += rp.excluded[i];
        lum_total += rp.lum[i];
        omega_total += rp.omega[i];
    }
    out.coeffs = sum_rows(rp.coeffs);
    out.residual = out.coeffs;
    out.lights.clear();
    out.excluded_texels = count;
    out.light_texels = 0;
    out.dropped_cells = 0;
    out.mean_luminance = omega_total > 0 ? lum_total / omega_total : 0.0;
    out.luminance_threshold = 0;
    if (!(extraction.threshold > 0))
        return true;

    // 2. The bright texels, grouped per grid cell (B×B texels, B ≈ cluster_degrees).
    const double thr = extraction.threshold * out.mean_luminance;
    out.luminance_threshold = thr;
    if (!(thr > 0) || !std::isfinite(thr))
        return true; // a black map: nothing is bright
    const int B = std::max(1, int(std::lround(extraction.cluster_degrees / (180.0 / H))));
    const BrightRows bright = find_bright_texels(view, rp, thr, B, par);
    const std::vector<Cell> cells
        = strongest_cells(bright, extraction.max_lights, out.dropped_cells);
    if (cells.empty())
        return true;
    std::vector<long> kept;
    for (const Cell& c : cells) {
        kept.push_back(c.key);
        out.light_texels += c.texels;
        DirectionalLight light;
        light.dir = c.lum_dir.normalized();
        light.power
            = V3d(light.dir.dot(c.flux[0]), light.dir.dot(c.flux[1]), light.dir.dot(c.flux[2]));
        light.texels = c.texels;
        out.lights.push_back(light);
    }

    // 3. The SH part without the lights' texels.
    residual_rows(view, rp, bright, kept, par);
    out.residual = sum_rows(rp.coeffs);
    return true;
}

V3d
split_irradiance(const Sh9& residual, const std::vector<DirectionalLight>& lights, const V3d& n)
{
    V3d e = sh9_irradiance(residual, n);
    e = V3d(std::max(e.x, 0.0), std::max(e.y, 0.0), std::max(e.z, 0.0)); // ringing
    for (const DirectionalLight& l : lights) {
        const double c = n.dot(l.dir);
        if (c > 0.0)
            e += c * l.power;
    }
    return e;
}

bool
rotate_latlong(ImageBuf& dst, const ImageBuf& src_in, double yaw, int nthreads)
{
    ImageBuf tmp;
    const ImageBuf& src = as_float_local(src_in, tmp);
    const OIIO::ImageSpec& spec = src.spec();
    const int W = spec.width, H = spec.height, nch = spec.nchannels;
    OIIO::ImageSpec out_spec = spec;
    out_spec.set_format(OIIO::TypeFloat);
    dst.reset(out_spec);
    // The source column of each output column: out(s') = src(s) with
    // d(s) = R_y(−yaw)·d(s'), found on the equator (a rotation about +Y keeps rows).
    std::vector<int> j0(W);
    std::vector<float> frac(W);
    for (int j = 0; j < W; ++j) {
        const V3d d = direction_from_latlong((j + 0.5) / W, 0.5, -yaw);
        double x = latlong_from_direction(d).x * W - 0.5;
        x -= W * std::floor(x / W);
        const double f = std::floor(x);
        j0[j] = int(f) % W;
        frac[j] = float(x - f);
        if (frac[j] < 1e-6f)
            frac[j] = 0.0f; // an exact column shift: copy, no interpolation
    }
    const float* in = static_cast<const float*>(src.localpixels());
    float* out = static_cast<float*>(dst.localpixels());
    OIIO::parallel_for(
        int64_t(0), int64_t(H),
        [&](int64_t i) {
            const float* row_in = in + size_t(i) * W * nch;
            float* row_out = out + size_t(i) * W * nch;
            for (int j = 0; j < W; ++j) {
                const float* a = row_in + size_t(j0[j]) * nch;
                const float* b = row_in + size_t((j0[j] + 1) % W) * nch;
                const float f = frac[j];
                for (int c = 0; c < nch; ++c)
                    row_out[size_t(j) * nch + c] = f == 0.0f ? a[c] : (1.0f - f) * a[c] + f * b[c];
            }
        },
        OIIO::paropt(nthreads));
    return true;
}

V3d
brightest_direction(const ImageBuf& panorama_in)
{
    ImageBuf tmp;
    const ImageBuf& pano = as_float_local(panorama_in, tmp);
    const int W = pano.spec().width, H = pano.spec().height, nch = pano.spec().nchannels;
    const float* p = static_cast<const float*>(pano.localpixels());
    auto lum = [&](int j, int i) {
        const float* t = p + (size_t(i) * W + size_t(j)) * nch;
        return luminance(t);
    };
    double best = -1e300;
    int bj = 0, bi = 0;
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            double sum = 0; // 3×3 box: wrap in longitude, clamp in latitude
            for (int di = -1; di <= 1; ++di)
                for (int dj = -1; dj <= 1; ++dj)
                    sum += lum((j + dj + W) % W, std::clamp(i + di, 0, H - 1));
            if (sum > best)
                best = sum, bj = j, bi = i;
        }
    return direction_from_latlong((bj + 0.5) / W, (bi + 0.5) / H);
}

bool
fit_mu(const Sh9& coeffs, const std::vector<V3d>& normals, const V3d& l_env, SkyModel model,
    RescaleFit& fit, std::string* error)
{
    return fit_mu(coeffs, {}, normals, l_env, model, fit, error);
}

bool
fit_mu(const Sh9& coeffs, const std::vector<DirectionalLight>& lights,
    const std::vector<V3d>& normals, const V3d& l_env, SkyModel model, RescaleFit& fit,
    std::string* error, MuMode mode)
{
    // Channels 0-2: R, G, B; 3: the Rec.709 luminance Y.
    auto luminance = [](const V3d& v) {
        return k_rec709_luminance[0] * v.x + k_rec709_luminance[1] * v.y
            + k_rec709_luminance[2] * v.z;
    };
    double num[4] = {}, den[4] = {}, target2 = 0;
    std::vector<V3d> irradiance(normals.size());
    for (size_t p = 0; p < normals.size(); ++p) {
        const V3d e = split_irradiance(coeffs, lights, normals[p]);
        irradiance[p] = e;
        const double c_p = sky_factor(model, normals[p]);
        const V3d target = c_p * l_env;
        for (int ch = 0; ch < 3; ++ch) {
            num[ch] += e[ch] * target[ch];
            den[ch] += e[ch] * e[ch];
        }
        num[3] += luminance(e) * luminance(target);
        den[3] += luminance(e) * luminance(e);
        target2 += target.length2();
    }
    const bool per_channel = mode == MuMode::Channels;
    for (int ch = per_channel ? 0 : 3; ch < (per_channel ? 3 : 4); ++ch)
        if (!(den[ch] > 0.0)) {
            if (error)
                *error = std::string("the panorama gives no irradiance in ")
                    + (ch < 3 ? std::string("channel ") + "RGB"[ch] : std::string("luminance"))
                    + " on any stroke normal (it is black there): μ is undefined";
            return false;
        }
    fit.mu = per_channel ? V3d(num[0] / den[0], num[1] / den[1], num[2] / den[2])
                         : V3d(num[3] / den[3]);
    double resid2 = 0;
    for (size_t p = 0; p < normals.size(); ++p) {
        const double c_p = sky_factor(model, normals[p]);
        for (int ch = 0; ch < 3; ++ch) {
            const double r = fit.mu[ch] * irradiance[p][ch] - c_p * l_env[ch];
            resid2 += r * r;
        }
    }
    fit.relative_rms = target2 > 0 ? std::sqrt(resid2 / target2) : 0.0;
    fit.pixels = long(normals.size());
    return true;
}

// ---------------------------------------------------------------------------
// The operator's C++ form
// ---------------------------------------------------------------------------

const ParamTable<ShRescaleSettings>&
sh_rescale_params()
{
    using S = ShRescaleSettings;
    static const auto table
        = ParamTable<S>()
              .add("yaw", &S::yaw, "rotate the panorama about +Y (degrees; latlong.h convention)",
                  -360, 360)
              .add("exclude_sun", &S::exclude_sun, "leave the sun disc out of the fit")
              .add("sun_radius", &S::sun_radius, "radius of the excluded sun disc (degrees)", 0.01,
                  90)
              .add("sun_source", &S::sun_source,
                  { { "brightest", SunSource::Brightest }, { "solve", SunSource::Solve } },
                  "where the panorama's sun is: brightest texel, or the solve's dfx:sundir")
              .add("sundir", &S::sundir,
                  "explicit sun direction x,y,z in the (rotated) panorama's world frame")
              .add("lights", &S::lights,
                  "sun + sky split: texels brighter than light_threshold x the map's mean "
                  "luminance become directional lights added exactly to E' (0 = pure "
                  "9-coefficient SH, the paper)")
              .add("light_threshold", &S::light_threshold,
                  "k: a texel is a light when its Rec.709 luminance exceeds k x the map's "
                  "solid-angle mean luminance (scale invariant; a sky of 2x contrast has none "
                  "at 5)",
                  1, 1e9)
              .add("light_cluster", &S::light_cluster,
                  "bright texels in the same grid cell of about this size (degrees) merge into one "
                  "light (0 = one light per texel)",
                  0, 45)
              .add("max_lights", &S::max_lights,
                  "at most this many lights (the most powerful cells); the other bright texels "
                  "stay in the SH part",
                  1, 65536)
              .add("cmodel", &S::cmodel,
                  { { "auto", ShCmodel::Auto }, { "hemisphere", ShCmodel::Hemisphere },
                      { "skydome", ShCmodel::Skydome } },
                  "C_p model: auto (the solve's dfx:Cmodel, else hemisphere), hemisphere, skydome")
              .add("lenv", &S::lenv,
                  "override L_env (RGB sky radiance); default the solve's dfx:Lenv")
              .add("mu", &S::mu,
                  { { "channels", MuMode::Channels }, { "luminance", MuMode::Luminance } },
                  "channels: one mu per channel, the panorama takes the solved sky's colour (the "
                  "paper); luminance: one mu from the Rec.709 luminances, the panorama keeps its "
                  "own colour (when the solve cannot tell the sky's colour, or the surroundings "
                  "are not a sky)");
    return table;
}

namespace {

std::string
size_text(const ImageBuf& img)
{
    return std::to_string(img.spec().width) + "x" + std::to_string(img.spec().height);
}

// Step 1: the inputs' layouts and sizes, L_env and the C_p model.
bool
check_inputs(ShRescaleResult& out, const ImageBuf& proxy, const ImageBuf& solve,
    const ImageBuf& pano, const ShRescaleSettings& s, V3d& l_env, SkyModel& model,
    std::string& cmodel_name)
{
    std::array<int, 7> proxy_channel;
    std::string why;
    if (!find_layout_channels(proxy.spec(), k_proxy_layout, proxy_channel, &why)) {
        out.error("input proxy " + why);
        return false;
    }
    if (solve.spec().channelindex(k_solve_layout.channels[k_solve_stroke_mask]) < 0) {
        out.error("input solve has no stroke.mask channel (is it a --strokesolve output?)");
        return false;
    }
    if (proxy.spec().width != solve.spec().width || proxy.spec().height != solve.spec().height) {
        out.error(
            "size mismatch: proxy is " + size_text(proxy) + " but solve is " + size_text(solve));
        return false;
    }
    const OIIO::ImageSpec& pspec = pano.spec();
    if (pspec.width != 2 * pspec.height) {
        out.error("input panorama is " + size_text(pano) + ", not a 2:1 lat-long map");
        return false;
    }
    if (pspec.nchannels < 3) {
        out.error(
            "input panorama has " + std::to_string(pspec.nchannels) + " channel(s); RGB is needed");
        return false;
    }
    std::vector<float> lenv_values;
    if (s.lenv)
        lenv_values = { float(s.lenv->x), float(s.lenv->y), float(s.lenv->z) };
    else if (!get_float_array(solve.spec(), "dfx:Lenv", lenv_values, 3)) {
        out.error("input solve has no dfx:Lenv metadata (3 floats) and no lenv= was given");
        return false;
    }
    l_env = V3d(lenv_values[0], lenv_values[1], lenv_values[2]);
    for (int c = 0; c < 3; ++c)
        if (!std::isfinite(l_env[c]) || l_env[c] < 0) {
            out.error("L_env = (" + std::to_string(l_env.x) + ", " + std::to_string(l_env.y) + ", "
                + std::to_string(l_env.z) + ") is not a finite non-negative radiance");
            return false;
        }
    cmodel_name = s.cmodel == ShCmodel::Skydome ? "skydome" : "hemisphere";
    if (s.cmodel == ShCmodel::Auto) {
        cmodel_name = solve.spec().get_string_attribute("dfx:Cmodel", "");
        if (cmodel_name.empty()) {
            cmodel_name = "hemisphere";
            out.info("solve has no dfx:Cmodel: C_p = π (hemisphere)");
        } else if (cmodel_name == "visibility") {
            // C_p = π·V_p occludes the new sky in the same directions as the old one, so
            // both sides of μ·E'(n_p) ≈ C_p·L_env scale by about V_p: the hemisphere fit.
            cmodel_name = "hemisphere";
            out.info("solve's dfx:Cmodel is visibility: μ fitted with C_p = π (the sky "
                     "visibility V_p scales both sides of the fit alike)");
        } else if (cmodel_name != "hemisphere" && cmodel_name != "skydome") {
            out.error("input solve's dfx:Cmodel is '" + cmodel_name
                + "'; expected hemisphere or skydome (or give cmodel=)");
            return false;
        }
    }
    model = cmodel_name == "skydome" ? SkyModel::Skydome : SkyModel::Hemisphere;
    return true;
}

// Step 2: the unit proxy normals under the stroke pixels (SOLVE stroke.mask > ½,
// PROXY A > 0), with warnings for pixels that had to be left out.
bool
stroke_normals(ShRescaleResult& out, const ImageBuf& proxy_in, const ImageBuf& solve_in,
    std::vector<V3d>& normals)
{
    const int cn = proxy_in.spec().channelindex("N.X"), cny = proxy_in.spec().channelindex("N.Y"),
              cnz = proxy_in.spec().channelindex("N.Z"), ca = proxy_in.spec().channelindex("A");
    const int cmask = solve_in.spec().channelindex("stroke.mask");
    ImageBuf t0, t1;
    const ImageBuf& proxy = as_float_local(proxy_in, t0);
    const ImageBuf& solve = as_float_local(solve_in, t1);
    const int W = proxy.spec().width, H = proxy.spec().height;
    const int pn = proxy.spec().nchannels, sn = solve.spec().nchannels;
    const float* pp = static_cast<const float*>(proxy.localpixels());
    const float* sp = static_cast<const float*>(solve.localpixels());
    long strokes = 0, off_proxy = 0, bad_normal = 0, renormalised = 0;
    for (size_t i = 0; i < size_t(W) * H; ++i) {
        const float m = sp[i * sn + cmask];
        if (!(m > 0.5f))
            continue;
        ++strokes;
        const float* q = pp + i * pn;
        if (!(q[ca] > 0.0f)) {
            ++off_proxy;
            continue;
        }
        V3d n(q[cn], q[cny], q[cnz]);
        const double len = n.length();
        if (!std::isfinite(len) || len < 1e-6) {
            ++bad_normal;
            continue;
        }
        if (std::abs(len - 1.0) > 1e-3)
            ++renormalised;
        normals.push_back(n / len);
    }
    if (strokes == 0) {
        out.error("input solve has no stroke pixels (stroke.mask is 0 everywhere)");
        return false;
    }
    if (off_proxy)
        out.warn(std::to_string(off_proxy) + " of " + std::to_string(strokes)
            + " stroke pixels lie outside the proxy (A = 0) and were ignored");
    if (bad_normal)
        out.warn(std::to_string(bad_normal)
            + " stroke pixels have NaN, infinite or zero proxy normals and were ignored");
    if (renormalised)
        out.warn(std::to_string(renormalised)
            + " stroke pixels have non-unit proxy normals (|N| off by > 1e-3); normalised");
    if (normals.empty()) {
        out.error("no usable stroke pixel: all " + std::to_string(strokes)
            + " lie outside the proxy or have invalid normals");
        return false;
    }
    return true;
}

// Step 3: the panorama as float, finite and non-negative (with warnings),
// rotated by yaw.
ImageBuf
clean_panorama(ShRescaleResult& out, const ImageBuf& pano_in, double yaw, int nthreads)
{
    ImageBuf pano;
    pano.copy(pano_in, OIIO::TypeFloat);
    float* p = static_cast<float*>(pano.localpixels());
    const int nch = pano.spec().nchannels;
    long nonfinite = 0, negative = 0;
    float most_negative = 0;
    for (size_t i = 0; i < size_t(pano.spec().width) * pano.spec().height; ++i)
        for (int c = 0; c < 3; ++c) {
            float& v = p[i * nch + c];
            if (!std::isfinite(v)) {
                ++nonfinite;
                v = 0.0f;
            } else if (v < 0.0f) {
                ++negative;
                most_negative = std::min(most_negative, v);
                v = 0.0f;
            }
        }
    if (nonfinite)
        out.warn("input panorama has " + std::to_string(nonfinite)
            + " NaN/Inf texel values; set to 0 (in the fit and the output)");
    if (negative)
        out.warn("input panorama has " + std::to_string(negative)
            + " negative texel values (down to " + std::to_string(most_negative)
            + "); clamped to 0");
    if (yaw != 0.0) {
        ImageBuf rotated;
        rotate_latlong(rotated, pano, yaw, nthreads);
        pano = std::move(rotated);
    }
    return pano;
}

// Step 4: the sun disc to leave out of the fit (radius 0: none).
bool
sun_to_exclude(ShRescaleResult& out, const ImageBuf& pano, const ImageBuf& solve,
    const ShRescaleSettings& s, V3d& sun, double& exclude_radius)
{
    exclude_radius = 0;
    sun = V3d(0, 1, 0);
    if (!s.exclude_sun)
        return true;
    exclude_radius = s.sun_radius * k_pi / 180.0;
    std::vector<float> v;
    if (s.sundir) {
        v = { float(s.sundir->x), float(s.sundir->y), float(s.sundir->z) };
        sun = V3d(v[0], v[1], v[2]);
    } else if (s.sun_source == SunSource::Solve) {
        if (!get_float_array(solve.spec(), "dfx:sundir", v, 3)) {
            out.error("sun_source=solve but the solve has no dfx:sundir metadata");
            return false;
        }
        sun = V3d(v[0], v[1], v[2]);
    } else {
        sun = brightest_direction(pano);
    }
    if (!(sun.length() > 1e-9) || !std::isfinite(sun.length())) {
        out.error("the sun direction to exclude is zero or not finite");
        return false;
    }
    sun.normalize();
    std::ostringstream text;
    text << "excluding the sun disc at (" << sun.x << ", " << sun.y << ", " << sun.z << "), radius "
         << float(s.sun_radius) << "°";
    out.info(text.str());
    return true;
}

// Step 6: the panorama × μ and the metadata of the split model.
bool
write_output(ShRescaleResult& out, const ImageBuf& pano, const ImageBuf& solve,
    const ShRescaleSettings& s, const V3d& l_env, const std::string& cmodel_name,
    double exclude_radius, const LightExtraction& extraction, int nthreads)
{
    const ShProjection& projection = out.projection;
    const RescaleFit& fit = out.fit;
    ImageBuf& dst = out.panorama;
    const float mu[3] = { float(fit.mu.x), float(fit.mu.y), float(fit.mu.z) };
    std::vector<float> scale(pano.spec().nchannels, 1.0f);
    std::copy(mu, mu + 3, scale.begin());
    if (!OIIO::ImageBufAlgo::mul(dst, pano, scale, {}, nthreads))
        return out.fail_from(dst, "scaling the panorama: ");
    OIIO::ImageSpec& meta = dst.specmod();
    set_float_array(meta, "dfx:mu", { mu[0], mu[1], mu[2] });
    std::vector<float> sh9, sh9_residual;
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c) {
            sh9.push_back(float(projection.coeffs[k][c] * fit.mu[c]));
            sh9_residual.push_back(float(projection.residual[k][c] * fit.mu[c]));
        }
    set_float_array(meta, "dfx:sh9", sh9);
    set_float_array(meta, "dfx:sh9_residual", sh9_residual);
    meta.attribute("dfx:bright_lights", int(projection.lights.size()));
    meta.attribute("dfx:bright_texels", int(projection.light_texels));
    meta.attribute("dfx:light_threshold", s.lights ? float(extraction.threshold) : 0.0f);
    if (!projection.lights.empty()) {
        std::vector<float> dirs, power;
        for (const DirectionalLight& l : projection.lights)
            for (int c = 0; c < 3; ++c) {
                dirs.push_back(float(l.dir[c]));
                power.push_back(float(l.power[c] * fit.mu[c]));
            }
        set_float_array(meta, "dfx:bright_light_dirs", dirs);
        set_float_array(meta, "dfx:bright_light_power", power);
    }
    meta.attribute("dfx:yaw", float(s.yaw));
    meta.attribute("dfx:sh9_sun_excluded", exclude_radius > 0 ? 1 : 0);
    set_float_array(meta, "dfx:Lenv", { float(l_env.x), float(l_env.y), float(l_env.z) });
    for (const char* name : { "dfx:Esun", "dfx:sundir" }) {
        std::vector<float> v;
        if (get_float_array(solve.spec(), name, v, 3))
            set_float_array(meta, name, v);
    }
    meta.attribute("dfx:Cmodel", cmodel_name);
    return true;
}

} // namespace

bool
sh_rescale(ShRescaleResult& out, const ImageBuf& proxy, const ImageBuf& solve,
    const ImageBuf& panorama, const ShRescaleSettings& s, ROI roi, int nthreads)
{
    auto progress = [&](double f) {
        if (s.progress)
            s.progress(f);
    };
    if (!require_no_roi(
            out, roi, "SHRescale: a ROI is not supported (the fit uses the whole panorama)"))
        return false;
    // 1.–2. Inputs, their layouts, and the stroke pixels' normals.
    V3d l_env;
    SkyModel model = SkyModel::Hemisphere;
    std::string cmodel_name;
    std::vector<V3d> normals;
    if (!check_inputs(out, proxy, solve, panorama, s, l_env, model, cmodel_name)
        || !stroke_normals(out, proxy, solve, normals))
        return false;
    progress(0.1);

    // 3.–4. The panorama, and the sun disc to leave out.
    const ImageBuf pano = clean_panorama(out, panorama, s.yaw * k_pi / 180.0, nthreads);
    progress(0.3);
    V3d sun;
    double exclude_radius = 0;
    if (!sun_to_exclude(out, pano, solve, s, sun, exclude_radius))
        return false;

    // 5. Project, fit.
    std::string why;
    LightExtraction extraction;
    if (s.lights) {
        extraction.threshold = s.light_threshold;
        extraction.cluster_degrees = s.light_cluster;
        extraction.max_lights = s.max_lights;
    }
    ShProjection& projection = out.projection;
    if (!sh_project(pano, projection, &why, sun, exclude_radius, nthreads, extraction)) {
        out.error("input panorama: " + why);
        return false;
    }
    if (exclude_radius > 0 && projection.excluded_texels == 0)
        out.warn("exclude_sun: no texel lies within sun_radius of the sun direction");
    if (s.lights) {
        std::ostringstream text;
        text << projection.lights.size() << " directional light(s) from " << projection.light_texels
             << " texel(s) with luminance > " << extraction.threshold << " x mean "
             << projection.mean_luminance;
        if (projection.dropped_cells)
            text << "; " << projection.dropped_cells
                 << " weaker bright cell(s) left in the SH part (max_lights)";
        out.info(text.str());
    }
    progress(0.7);
    RescaleFit& fit = out.fit;
    if (!fit_mu(projection.residual, projection.lights, normals, l_env, model, fit, &why, s.mu)) {
        out.error(why);
        return false;
    }
    if (s.mu == MuMode::Luminance) {
        if (fit.mu.x == 0.0)
            out.warn("μ = 0: L_env's luminance is 0");
    } else {
        for (int c = 0; c < 3; ++c)
            if (fit.mu[c] == 0.0)
                out.warn(std::string("μ = 0 in channel ") + "RGB"[c] + ": L_env is 0 there");
    }
    {
        std::ostringstream text;
        text << "mu = (" << fit.mu.x << ", " << fit.mu.y << ", " << fit.mu.z << ") over "
             << fit.pixels << " stroke pixels, relative rms residual " << fit.relative_rms;
        out.info(text.str());
    }

    // 6. Scale, and the metadata.
    if (!write_output(
            out, pano, solve, s, l_env, cmodel_name, exclude_radius, extraction, nthreads))
        return false;
    progress(1.0);
    return true;
}

ShRescaleResult
sh_rescale(const ImageBuf& proxy, const ImageBuf& solve, const ImageBuf& panorama,
    const ShRescaleSettings& settings, ROI roi, int nthreads)
{
    ShRescaleResult out;
    if (!sh_rescale(out, proxy, solve, panorama, settings, roi, nthreads) && !out.has_error())
        out.error("SHRescale: failed");
    return out;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
ShRescaleOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "SHRescale";
        d.verb = "shrescale";
        d.help = "Rescale a new HDR panorama to the photo's sky light (SH irradiance fit)";
        d.description
            = "Paper §4.5. Projects the lat-long panorama on 9 real SH (exact per-row solid\n"
              "angle), evaluates irradiance E'(n) with Ramamoorthi–Hanrahan eq. 13 (clamped\n"
              "at 0), and fits per channel over the stroke pixels p (SOLVE stroke.mask = 1 and\n"
              "PROXY A > 0):  μ = Σ E'(n_p)·C_p·L_env / Σ E'(n_p)²,  C_p = π (hemisphere) or\n"
              "π(1+n·up)/2 (skydome), L_env from the solve's dfx:Lenv. mu=luminance: one μ\n"
              "for all channels from the Rec.709 luminances Y(E'), Y(L_env) (the panorama\n"
              "keeps its colour). Output: the panorama\n"
              "(rotated by yaw) × μ, metadata dfx:mu, dfx:sh9 (coefficients of the output map,\n"
              "27 floats coefficient-major: L00.R L00.G L00.B L1-1.R ...; with exclude_sun,\n"
              "of the map without the sun disc, as used by the fit), dfx:yaw, and\n"
              "dfx:Esun/dfx:Lenv/dfx:sundir/dfx:Cmodel copied from the solve.\n"
              "exclude_sun leaves a disc of sun_radius degrees around the sun out of the fit\n"
              "(the sun is modelled by E_sun); the sun is the brightest texel, or the solve's\n"
              "dfx:sundir (sun_source=solve), or sundir=x,y,z. NaN/Inf texels are set to 0\n"
              "and negative ones clamped to 0, each with a warning.\n"
              "Sun + sky split (lights=1, default): texels with luminance > light_threshold x\n"
              "the mean luminance (of the texels not excluded) are taken out of the SH\n"
              "projection and grouped per grid cell of light_cluster degrees into directional\n"
              "lights j (direction ω_j = luminance-weighted mean of the texel centres, power\n"
              "Φ_j = ω_j·Σ L ΔΩ ω per channel); E'(n) = max(0, E_SH9(rest)) + Σ Φ_j max(0, "
              "n·ω_j).\n"
              "Excluded sun-disc texels are in neither part. No texel above the threshold:\n"
              "exactly the 9-coefficient result. Metadata: dfx:sh9_residual (27 floats, the\n"
              "SH part x μ), dfx:bright_lights (count), dfx:bright_light_dirs and\n"
              "dfx:bright_light_power (3 floats per light, power x μ), dfx:bright_texels.\n"
              "Stack: proxy solve panorama --shrescale  (pops 3, pushes the rescaled panorama).";
        d.inputs = { { "proxy", PortKind::Data, "PROXY image (N.X N.Y N.Z ... A)" },
            { "solve", PortKind::Data, "SOLVE image (stroke.mask, dfx:Lenv)" },
            { "panorama", PortKind::Colour, "the new lat-long HDR panorama (2:1)" } };
        d.outputs = { { "panorama", PortKind::Colour, "the panorama × μ" } };
        d.params = sh_rescale_params().declarations();
        return d;
    }();
    return d;
}

bool
ShRescaleOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ShRescaleSettings settings;
    if (!sh_rescale_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    ShRescaleResult result = sh_rescale(
        *inputs[0].image, *inputs[1].image, *inputs[2].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::colour(std::move(result.panorama), inputs[2].colorspace, "shrescale") };
    return true;
}

} // namespace dfx
