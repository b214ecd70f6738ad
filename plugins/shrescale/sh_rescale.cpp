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

#include <dfx/latlong.h>
#include <dfx/metadata.h>

using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

namespace {

// Basis constants (tech-research §1.1), exact.
const double k_y00 = 0.5 / std::sqrt(k_pi); // 1/(2√π)
const double k_y1 = std::sqrt(3.0 / (4.0 * k_pi)); // √(3/4π)
const double k_y2 = 0.5 * std::sqrt(15.0 / k_pi); // ½√(15/π)
const double k_y20 = 0.25 * std::sqrt(5.0 / k_pi); // ¼√(5/π)
const double k_y22 = 0.25 * std::sqrt(15.0 / k_pi); // ¼√(15/π)
// R&H eq. 13 constants from A_0 = π, A_1 = 2π/3, A_2 = π/4 (tech-research §1.3).
const double k_c1 = (k_pi / 4.0) * k_y22;
const double k_c2 = (2.0 * k_pi / 3.0) * k_y1 / 2.0;
const double k_c3 = 3.0 * (k_pi / 4.0) * k_y20;
const double k_c4 = k_pi * k_y00;
const double k_c5 = (k_pi / 4.0) * k_y20;

const ImageBuf&
as_float_local(const ImageBuf& src, ImageBuf& tmp)
{
    if (src.spec().format == OIIO::TypeFloat && src.localpixels())
        return src;
    tmp.copy(src, OIIO::TypeFloat);
    return tmp;
}

} // namespace

std::array<double, 9>
sh_basis(const V3d& d)
{
    return { k_y00, k_y1 * d.y, k_y1 * d.z, k_y1 * d.x, k_y2 * d.x * d.y, k_y2 * d.y * d.z,
        k_y20 * (3.0 * d.z * d.z - 1.0), k_y2 * d.x * d.z, k_y22 * (d.x * d.x - d.y * d.y) };
}

V3d
sh_irradiance(const Sh9& L, const V3d& n)
{
    const double x = n.x, y = n.y, z = n.z;
    // R&H 2001 eq. 13, per channel.
    return k_c1 * L[8] * (x * x - y * y) + k_c3 * L[6] * z * z + k_c4 * L[0] - k_c5 * L[6]
        + 2.0 * k_c1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z)
        + 2.0 * k_c2 * (L[3] * x + L[1] * y + L[2] * z);
}

namespace {

// One block of the projection's fast path: texels [j0, j1) of `row` (nch
// floats each; every texel is read as 4 floats, the 4th ignored), in float,
// into acc[5] (Σ L, Σ L ex, Σ L ez, Σ L ex², Σ L ex ez; lanes R, G, B) and the
// per-channel maximum; `wts` holds the 4 float column weights of each column. One out-of-line copy,
// so that pass 1 and the light extraction's re-evaluation of a block give bit-identical sums.
__attribute__((noinline)) void
block_kernel(const float* row, int nch, int j0, int j1, const float* wts,
    OIIO::simd::vfloat4 acc[5], OIIO::simd::vfloat4& amax)
{
    using OIIO::simd::shuffle;
    using OIIO::simd::vfloat4;
    vfloat4 a1 = 0.0f, ax = 0.0f, az = 0.0f, axx = 0.0f, axz = 0.0f, am = 0.0f;
    for (int j = j0; j < j1; ++j) {
        const vfloat4 v(row + size_t(j) * nch);
        const vfloat4 w(wts + size_t(j) * 4); // ex, ez, ex², ex·ez of column j
        a1 += v;
        ax += v * shuffle<0>(w);
        az += v * shuffle<1>(w);
        axx += v * shuffle<2>(w);
        axz += v * shuffle<3>(w);
        am = OIIO::simd::max(am, v);
    }
    acc[0] = a1, acc[1] = ax, acc[2] = az, acc[3] = axx, acc[4] = axz;
    amax = am;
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
    const float* pixels = static_cast<const float*>(pano.localpixels());
    const int nch = spec.nchannels;
    // Rows are tasks however few there are (OIIO's default keeps a range of
    // fewer than 1024 items on one thread: a 1024×512 map, the light rows).
    OIIO::paropt par(nthreads);
    par.minitems(1);

    // Separable directions (latlong.h): the texel (j, i) looks along
    // (c·ex, y, c·ez), c = cos(latitude) and y = sin(latitude) varying with the
    // row, (ex, 0, ez) the column's direction on the equator. Every basis
    // function is a product of a row factor and a column factor, so each is
    // integrated EXACTLY over the texel (the map is taken as constant per texel):
    //   column means over φ of ex, ez, ex², ex·ez from the column's edge
    //   directions; row means over y (dΩ = dφ dy) of y, y², c, c·y.
    // A constant map then projects to exactly (2√π L, 0, ..., 0).
    std::vector<double> ex(W), ez(W), exx(W), exz(W), cx(W), cz(W);
    {
        const double dphi = 2.0 * k_pi / W;
        V3d left = direction_from_latlong(0.0, 0.5);
        for (int j = 0; j < W; ++j) {
            const V3d right = direction_from_latlong(double(j + 1) / W, 0.5);
            // ex = −sin φ, ez = cos φ along the column (φ increasing with s):
            // ∫ex dφ = Δez, ∫ez dφ = −Δex, ∫ex² dφ = Δφ/2 + Δ(ex·ez)/2,
            // ∫ex·ez dφ = −Δ(ex²)/2.
            ex[j] = (right.z - left.z) / dphi;
            ez[j] = -(right.x - left.x) / dphi;
            exx[j] = 0.5 + 0.5 * (right.x * right.z - left.x * left.z) / dphi;
            exz[j] = -0.5 * (right.x * right.x - left.x * left.x) / dphi;
            left = right;
            // The column's centre direction on the equator (for the lights).
            const V3d centre = direction_from_latlong((j + 0.5) / W, 0.5);
            cx[j] = centre.x, cz[j] = centre.z;
        }
    }
    std::vector<float> wts(size_t(W) * 4); // interleaved float weights: one load per texel
    for (int j = 0; j < W; ++j) {
        wts[size_t(j) * 4 + 0] = float(ex[j]), wts[size_t(j) * 4 + 1] = float(ez[j]);
        wts[size_t(j) * 4 + 2] = float(exx[j]), wts[size_t(j) * 4 + 3] = float(exz[j]);
    }
    const double cos_exclude = exclude_radius > 0 ? std::cos(exclude_radius) : 2.0;
    const V3d sun = exclude_radius > 0 ? exclude_dir.normalized() : V3d(0, 1, 0);
    const double wr = 0.2126, wg = 0.7152, wb = 0.0722; // Rec.709 luminance
    auto luminance = [&](const float* p) { return wr * p[0] + wg * p[1] + wb * p[2]; };

    // Per-row geometry: row means and the centre's latitude.
    struct RowGeom {
        double dw, m_y, m_yy, m_c, m_cy, m_cc, y, c;
        bool maybe_sun;
    };
    auto row_geom = [&](int i) {
        RowGeom g;
        const double y_top = direction_from_latlong(0.5, double(i) / H).y;
        const double y_bottom = direction_from_latlong(0.5, double(i + 1) / H).y;
        const double dy = y_top - y_bottom;
        g.dw = latlong_texel_solid_angle(i, W, H); // = (2π/W)·dy
        auto c_integral = [](double u) { // ∫ √(1−u²) du
            const double v = std::clamp(u, -1.0, 1.0);
            return 0.5 * (v * std::sqrt(1.0 - v * v) + std::asin(v));
        };
        auto cy_integral = [](double u) { // ∫ u √(1−u²) du
            const double v = std::clamp(u, -1.0, 1.0);
            return -std::pow(1.0 - v * v, 1.5) / 3.0;
        };
        g.m_y = 0.5 * (y_top * y_top - y_bottom * y_bottom) / dy;
        g.m_yy = (y_top * y_top * y_top - y_bottom * y_bottom * y_bottom) / (3.0 * dy);
        g.m_c = (c_integral(y_top) - c_integral(y_bottom)) / dy;
        g.m_cy = (cy_integral(y_top) - cy_integral(y_bottom)) / dy;
        g.m_cc = 1.0 - g.m_yy;
        // The row's centre, for the sun-disc test and the lights' directions.
        const V3d d_row = direction_from_latlong(0.5, (i + 0.5) / H);
        g.y = d_row.y, g.c = std::hypot(d_row.x, d_row.z);
        // Can the sun disc reach this row? (latitude band test, half a row of slack)
        const double row_lat = std::asin(std::clamp(g.y, -1.0, 1.0));
        const double sun_lat = std::asin(std::clamp(sun.y, -1.0, 1.0));
        g.maybe_sun
            = cos_exclude <= 1.0 && std::abs(row_lat - sun_lat) <= exclude_radius + k_pi / H;
        return g;
    };
    auto in_disc = [&](const RowGeom& g, int j) {
        return g.c * ex[j] * sun.x + g.y * sun.y + g.c * ez[j] * sun.z >= cos_exclude;
    };
    // Row sums per channel: Σ L, Σ L ex, Σ L ez, Σ L ex², Σ L ex ez.
    struct Sums {
        double s[5][3] = {};
    };
    auto finish = [&](const RowGeom& g, const Sums& sums, std::array<double, 27>& r) {
        const auto& [s1, sx, sz, sxx, sxz] = sums.s;
        for (int ch = 0; ch < 3; ++ch) {
            const double szz = s1[ch] - sxx[ch]; // column means: ex² + ez² = 1
            r[0 * 3 + ch] = k_y00 * s1[ch] * g.dw;
            r[1 * 3 + ch] = k_y1 * g.m_y * s1[ch] * g.dw;
            r[2 * 3 + ch] = k_y1 * g.m_c * sz[ch] * g.dw;
            r[3 * 3 + ch] = k_y1 * g.m_c * sx[ch] * g.dw;
            r[4 * 3 + ch] = k_y2 * g.m_cy * sx[ch] * g.dw;
            r[5 * 3 + ch] = k_y2 * g.m_cy * sz[ch] * g.dw;
            r[6 * 3 + ch] = k_y20 * (3.0 * g.m_cc * szz - s1[ch]) * g.dw;
            r[7 * 3 + ch] = k_y2 * g.m_cc * sxz[ch] * g.dw;
            r[8 * 3 + ch] = k_y22 * (g.m_cc * sxx[ch] - g.m_yy * s1[ch]) * g.dw;
        }
    };
    // Adds (sign +1) or removes (−1) one texel in double.
    auto texel_double = [&](Sums& sums, const float* p, int j, double sign) {
        const double w[5] = { 1.0, ex[j], ez[j], exx[j], exz[j] };
        for (int ch = 0; ch < 3; ++ch)
            for (int m = 0; m < 5; ++m)
                sums.s[m][ch] += sign * double(p[ch]) * w[m];
    };
    // The exact (double) row sum over the texels `keep(j)` accepts (rows the
    // sun disc can reach).
    auto slow_row = [&](int i, Sums& s, auto keep) {
        const float* row = pixels + size_t(i) * W * nch;
        for (int j = 0; j < W; ++j)
            if (keep(j))
                texel_double(s, row + size_t(j) * nch, j, 1.0);
    };
    // Fast path: blocks of 128 texels in float (one texel's R, G, B, + one
    // value of the next texel, ignored, in a 4-lane register: five
    // multiply-adds and one max per texel), flushed into double sums after each
    // block (float partial sums of 128 terms: relative rounding ~1e-6). With 3
    // channels the last texel has no 4th value and is added in double.
    constexpr int k_block = 128;
    const int last = (nch == 3) ? W - 1 : W;
    const int nblocks = (last + k_block - 1) / k_block;
    auto add_block = [&](Sums& sums, const OIIO::simd::vfloat4 acc[5], double sign) {
        for (int m = 0; m < 5; ++m) {
            float t[4];
            acc[m].store(t);
            for (int ch = 0; ch < 3; ++ch)
                sums.s[m][ch] += sign * double(t[ch]);
        }
    };
    // Luminance bound of a block: Σ_c w_c max L_c ≥ every texel's luminance.
    auto bound_of = [&](const float mx[3]) { return wr * mx[0] + wg * mx[1] + wb * mx[2]; };

    // Pass 1: the projection of every texel (but the sun disc), the row's
    // luminance integral and a luminance bound per block of 128 texels, so that
    // the light extraction visits only blocks that can hold a light.
    std::vector<std::array<double, 27>> rows(H);
    std::vector<Sums> row_sums(H);
    std::vector<long> excluded(H, 0);
    std::vector<double> row_lum(H, 0.0), row_omega(H, 0.0), row_bound(H, 0.0);
    std::vector<float> block_bound(size_t(H) * nblocks, 0.0f);
    OIIO::parallel_for(
        int64_t(0), int64_t(H),
        [&](int64_t i64) {
            const int i = int(i64);
            const RowGeom g = row_geom(i);
            Sums& s = row_sums[i];
            const float* row = pixels + size_t(i) * W * nch;
            float* bb = block_bound.data() + size_t(i) * nblocks;
            if (!g.maybe_sun) {
                for (int b = 0; b < nblocks; ++b) {
                    OIIO::simd::vfloat4 acc[5], amax;
                    block_kernel(row, nch, b * k_block, std::min(last, (b + 1) * k_block),
                        wts.data(), acc, amax);
                    add_block(s, acc, 1.0);
                    float mx[4];
                    amax.store(mx);
                    bb[b] = float(bound_of(mx));
                }
                for (int j = last; j < W; ++j) {
                    const float* p = row + size_t(j) * nch;
                    texel_double(s, p, j, 1.0);
                    const float mx[3] = { p[0], p[1], p[2] };
                    bb[nblocks - 1] = std::max(bb[nblocks - 1], float(bound_of(mx)));
                }
            } else {
                slow_row(i, s, [&](int j) {
                    if (in_disc(g, j)) {
                        ++excluded[i];
                        return false;
                    }
                    const int b = std::min(j / k_block, nblocks - 1);
                    bb[b] = std::max(bb[b], float(luminance(row + size_t(j) * nch)));
                    return true;
                });
            }
            finish(g, s, rows[i]);
            row_lum[i] = (wr * s.s[0][0] + wg * s.s[0][1] + wb * s.s[0][2]) * g.dw;
            row_omega[i] = double(W - excluded[i]) * g.dw;
            row_bound[i] = *std::max_element(bb, bb + nblocks);
        },
        par);
    // Sum the rows in order: deterministic whatever the thread count.
    Sh9 sum;
    sum.fill(V3d(0.0)); // Imath vectors are not zeroed by value-initialisation
    long count = 0;
    double lum_total = 0, omega_total = 0;
    for (int i = 0; i < H; ++i) {
        for (int k = 0; k < 9; ++k)
            sum[k] += V3d(rows[i][k * 3], rows[i][k * 3 + 1], rows[i][k * 3 + 2]);
        count += excluded[i];
        lum_total += row_lum[i];
        omega_total += row_omega[i];
    }
    out.coeffs = sum;
    out.residual = sum;
    out.lights.clear();
    out.excluded_texels = count;
    out.light_texels = 0;
    out.dropped_cells = 0;
    out.mean_luminance = omega_total > 0 ? lum_total / omega_total : 0.0;
    out.luminance_threshold = 0;
    if (!(extraction.threshold > 0))
        return true;

    // Pass 2: in the blocks that can hold a texel above the threshold, the
    // bright texels (outside the sun disc) are accumulated per grid cell (B×B
    // texels, B ≈ cluster_degrees).
    const double thr = extraction.threshold * out.mean_luminance;
    out.luminance_threshold = thr;
    if (!(thr > 0) || !std::isfinite(thr))
        return true; // a black map: nothing is bright
    const int B = std::max(1, int(std::lround(extraction.cluster_degrees / (180.0 / H))));
    const long cell_cols = (W + B - 1) / B;
    struct Cell {
        long key = 0;
        V3d lum_dir = V3d(0.0); // Σ lum ΔΩ ω
        V3d flux[3] = { V3d(0.0), V3d(0.0), V3d(0.0) }; // Σ L_c ΔΩ ω per channel
        double lum_power = 0; // Σ lum ΔΩ (ranking)
        long texels = 0;
        double raw[3][3] = {}; // within one row: Σ L_c cx, Σ L_c, Σ L_c cz per channel c
    };
    std::vector<int> candidates;
    for (int i = 0; i < H; ++i)
        if (row_bound[i] > thr)
            candidates.push_back(i);
    std::vector<std::vector<Cell>> row_cells(candidates.size());
    std::vector<std::vector<int>> row_bright(candidates.size()); // columns, increasing
    std::vector<long> col_cell(W);
    for (int j = 0; j < W; ++j)
        col_cell[j] = j / B;
    OIIO::parallel_for(
        int64_t(0), int64_t(candidates.size()),
        [&](int64_t r) {
            const int i = candidates[r];
            const RowGeom g = row_geom(i);
            const float* row = pixels + size_t(i) * W * nch;
            const float* bb = block_bound.data() + size_t(i) * nblocks;
            std::vector<Cell>& cells = row_cells[r];
            const long cell_row = long(i / B) * cell_cols;
            for (int b = 0; b < nblocks; ++b) {
                if (!(bb[b] > thr))
                    continue;
                const int j1 = b == nblocks - 1 ? W : (b + 1) * k_block;
                for (int j = b * k_block; j < j1; ++j) {
                    const float* p = row + size_t(j) * nch;
                    const double lum = luminance(p);
                    if (!(lum > thr) || (g.maybe_sun && in_disc(g, j)))
                        continue;
                    row_bright[r].push_back(j);
                    const long key = cell_row + col_cell[j];
                    if (cells.empty() || cells.back().key != key) {
                        cells.emplace_back();
                        cells.back().key = key;
                    }
                    Cell& cell = cells.back();
                    for (int ch = 0; ch < 3; ++ch) {
                        const double v = p[ch];
                        cell.raw[ch][0] += v * cx[j], cell.raw[ch][1] += v,
                            cell.raw[ch][2] += v * cz[j];
                    }
                    ++cell.texels;
                }
            }
            // The texel centres are (c·cx_j, y, c·cz_j) on this row, ΔΩ the
            // row's: the cell's sums from the raw ones; luminance is linear.
            const double wl[3] = { wr, wg, wb };
            for (Cell& cell : cells) {
                for (int ch = 0; ch < 3; ++ch) {
                    cell.flux[ch] = g.dw
                        * V3d(g.c * cell.raw[ch][0], g.y * cell.raw[ch][1], g.c * cell.raw[ch][2]);
                    cell.lum_dir += wl[ch] * cell.flux[ch];
                    cell.lum_power += wl[ch] * g.dw * cell.raw[ch][1];
                }
            }
        },
        par);
    // Merge the rows' cells in order (deterministic), keep the most powerful.
    std::map<long, Cell> merged;
    for (const std::vector<Cell>& cells : row_cells)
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
    const size_t cap = size_t(std::max(1, extraction.max_lights));
    if (cells.size() > cap) {
        std::sort(cells.begin(), cells.end(), [](const Cell& a, const Cell& b) {
            return a.lum_power != b.lum_power ? a.lum_power > b.lum_power : a.key < b.key;
        });
        out.dropped_cells = long(cells.size() - cap);
        cells.resize(cap);
        std::sort(
            cells.begin(), cells.end(), [](const Cell& a, const Cell& b) { return a.key < b.key; });
    }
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
    auto is_kept = [&](long key) { return std::binary_search(kept.begin(), kept.end(), key); };

    // Pass 3: the residual rows, without the texels of the kept cells. A row
    // the sun disc can reach is re-summed in double; any other row keeps its
    // pass-1 sums minus, for each block holding a light texel, that block's
    // float sums (recomputed bit for bit by block_kernel) plus the same block's
    // sums with the light texels zeroed; so the rest keeps its exact rounding.
    OIIO::parallel_for(
        int64_t(0), int64_t(candidates.size()),
        [&](int64_t r) {
            const int i = candidates[r];
            // The row's bright texels come cell after cell (row_cells[r] in
            // column order, row_bright[r] likewise): one lookup per cell.
            std::vector<int> taken;
            size_t t0 = 0;
            for (const Cell& c : row_cells[r]) {
                if (is_kept(c.key))
                    taken.insert(taken.end(), row_bright[r].begin() + t0,
                        row_bright[r].begin() + t0 + c.texels);
                t0 += size_t(c.texels);
            }
            if (taken.empty())
                return;
            const RowGeom g = row_geom(i);
            const float* row = pixels + size_t(i) * W * nch;
            Sums s;
            if (g.maybe_sun) {
                slow_row(i, s, [&](int j) {
                    return !in_disc(g, j) && !std::binary_search(taken.begin(), taken.end(), j);
                });
            } else {
                s = row_sums[i];
                std::vector<float> copy(size_t(k_block + 1) * nch);
                for (size_t t = 0; t < taken.size();) {
                    const int j = taken[t];
                    if (j >= last) { // the double-summed last texel
                        texel_double(s, row + size_t(j) * nch, j, -1.0);
                        ++t;
                        continue;
                    }
                    const int b = j / k_block, j0 = b * k_block;
                    const int j1 = std::min(last, j0 + k_block);
                    OIIO::simd::vfloat4 acc[5], amax;
                    block_kernel(row, nch, j0, j1, wts.data(), acc, amax);
                    add_block(s, acc, -1.0);
                    // The block's texels (and the next texel's first value, read
                    // as the ignored 4th lane) with the light texels zeroed; the
                    // copy starts at texel j0, so do the weights passed.
                    const size_t n = size_t(std::min(W, j1 + 1) - j0) * nch;
                    std::copy(row + size_t(j0) * nch, row + size_t(j0) * nch + n, copy.begin());
                    for (; t < taken.size() && taken[t] < j1; ++t)
                        std::fill_n(copy.data() + size_t(taken[t] - j0) * nch, 3, 0.0f);
                    block_kernel(
                        copy.data(), nch, 0, j1 - j0, wts.data() + size_t(j0) * 4, acc, amax);
                    add_block(s, acc, 1.0);
                }
            }
            finish(g, s, rows[i]);
        },
        par);
    Sh9 residual;
    residual.fill(V3d(0.0));
    for (int i = 0; i < H; ++i)
        for (int k = 0; k < 9; ++k)
            residual[k] += V3d(rows[i][k * 3], rows[i][k * 3 + 1], rows[i][k * 3 + 2]);
    out.residual = residual;
    return true;
}

V3d
split_irradiance(const Sh9& residual, const std::vector<DirectionalLight>& lights, const V3d& n)
{
    V3d e = sh_irradiance(residual, n);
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
        return 0.2126 * t[0] + 0.7152 * t[1] + 0.0722 * t[2];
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
    std::string* error)
{
    double num[3] = {}, den[3] = {}, target2 = 0;
    std::vector<V3d> irradiance(normals.size());
    const V3d up(0, 1, 0);
    for (size_t p = 0; p < normals.size(); ++p) {
        const V3d e = split_irradiance(coeffs, lights, normals[p]);
        irradiance[p] = e;
        const double c_p
            = model == SkyModel::Hemisphere ? k_pi : k_pi * (1.0 + normals[p].dot(up)) / 2.0;
        const V3d target = c_p * l_env;
        for (int ch = 0; ch < 3; ++ch) {
            num[ch] += e[ch] * target[ch];
            den[ch] += e[ch] * e[ch];
        }
        target2 += target.length2();
    }
    for (int ch = 0; ch < 3; ++ch)
        if (!(den[ch] > 0.0)) {
            if (error)
                *error = std::string("the panorama gives no irradiance in channel ") + "RGB"[ch]
                    + " on any stroke normal (it is black there): μ is undefined";
            return false;
        }
    fit.mu = V3d(num[0] / den[0], num[1] / den[1], num[2] / den[2]);
    double resid2 = 0;
    for (size_t p = 0; p < normals.size(); ++p) {
        const double c_p
            = model == SkyModel::Hemisphere ? k_pi : k_pi * (1.0 + normals[p].dot(up)) / 2.0;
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
              "π(1+n·up)/2 (skydome), L_env from the solve's dfx:Lenv. Output: the panorama\n"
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
        auto param = [&](std::string name, ParamType type, std::string def, std::string help,
                         double lo = -std::numeric_limits<double>::infinity(),
                         double hi = std::numeric_limits<double>::infinity()) {
            ParamDesc p;
            p.name = std::move(name), p.type = type, p.default_value = std::move(def);
            p.help = std::move(help), p.min_value = lo, p.max_value = hi;
            d.params.push_back(p);
            return &d.params.back();
        };
        param("yaw", ParamType::Float, "0",
            "rotate the panorama about +Y (degrees; latlong.h convention)", -360, 360);
        param("exclude_sun", ParamType::Bool, "0", "leave the sun disc out of the fit");
        param("sun_radius", ParamType::Float, "3", "radius of the excluded sun disc (degrees)",
            0.01, 90);
        param("sun_source", ParamType::Enum, "brightest",
            "where the panorama's sun is: brightest texel, or the solve's dfx:sundir")
            ->choices
            = { "brightest", "solve" };
        param("sundir", ParamType::FloatList, "",
            "explicit sun direction x,y,z in the (rotated) panorama's world frame")
            ->list_size
            = 3;
        param("lights", ParamType::Bool, "1",
            "sun + sky split: texels brighter than light_threshold x the map's mean luminance "
            "become directional lights added exactly to E' (0 = pure 9-coefficient SH, the "
            "paper)");
        param("light_threshold", ParamType::Float, "5",
            "k: a texel is a light when its Rec.709 luminance exceeds k x the map's "
            "solid-angle mean luminance (scale invariant; a sky of 2x contrast has none at 5)",
            1, 1e9);
        param("light_cluster", ParamType::Float, "6",
            "bright texels in the same grid cell of about this size (degrees) merge into one "
            "light (0 = one light per texel)",
            0, 45);
        param("max_lights", ParamType::Int, "256",
            "at most this many lights (the most powerful cells); the other bright texels stay "
            "in the SH part",
            1, 65536);
        param("cmodel", ParamType::Enum, "auto",
            "C_p model: auto (the solve's dfx:Cmodel, else hemisphere), hemisphere, skydome")
            ->choices
            = { "auto", "hemisphere", "skydome" };
        param("lenv", ParamType::FloatList, "",
            "override L_env (RGB sky radiance); default the solve's dfx:Lenv")
            ->list_size
            = 3;
        return d;
    }();
    return d;
}

namespace {

int
channel(const ImageBuf& img, const char* name)
{
    return img.spec().channelindex(name);
}

std::string
size_text(const ImageBuf& img)
{
    return std::to_string(img.spec().width) + "x" + std::to_string(img.spec().height);
}

} // namespace

bool
ShRescaleOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    const ImageBuf& proxy_in = *inputs[0].image;
    const ImageBuf& solve_in = *inputs[1].image;
    const ImageBuf& pano_in = *inputs[2].image;

    // 1. Inputs and their layouts.
    const int cn = channel(proxy_in, "N.X"), cny = channel(proxy_in, "N.Y"),
              cnz = channel(proxy_in, "N.Z"), ca = channel(proxy_in, "A");
    if (cn < 0 || cny < 0 || cnz < 0 || ca < 0)
        return ctx.fail("input proxy has no N.X/N.Y/N.Z/A channels (is it a --proxy output?)");
    const int cmask = channel(solve_in, "stroke.mask");
    if (cmask < 0)
        return ctx.fail("input solve has no stroke.mask channel (is it a --strokesolve output?)");
    if (proxy_in.spec().width != solve_in.spec().width
        || proxy_in.spec().height != solve_in.spec().height)
        return ctx.fail("size mismatch: proxy is " + size_text(proxy_in) + " but solve is "
            + size_text(solve_in));
    const OIIO::ImageSpec& pspec = pano_in.spec();
    if (pspec.width != 2 * pspec.height)
        return ctx.fail("input panorama is " + size_text(pano_in) + ", not a 2:1 lat-long map");
    if (pspec.nchannels < 3)
        return ctx.fail(
            "input panorama has " + std::to_string(pspec.nchannels) + " channel(s); RGB is needed");

    std::vector<float> lenv_values;
    if (params.has("lenv"))
        lenv_values = params.get_floats("lenv");
    else if (!get_float_array(solve_in.spec(), "dfx:Lenv", lenv_values, 3))
        return ctx.fail("input solve has no dfx:Lenv metadata (3 floats) and no lenv= was given");
    const V3d l_env(lenv_values[0], lenv_values[1], lenv_values[2]);
    for (int c = 0; c < 3; ++c)
        if (!std::isfinite(l_env[c]) || l_env[c] < 0)
            return ctx.fail("L_env = (" + std::to_string(l_env.x) + ", " + std::to_string(l_env.y)
                + ", " + std::to_string(l_env.z) + ") is not a finite non-negative radiance");

    std::string cmodel = params.get_string("cmodel");
    if (cmodel == "auto") {
        cmodel = solve_in.spec().get_string_attribute("dfx:Cmodel", "");
        if (cmodel.empty()) {
            cmodel = "hemisphere";
            ctx.info("solve has no dfx:Cmodel: C_p = π (hemisphere)");
        } else if (cmodel != "hemisphere" && cmodel != "skydome") {
            return ctx.fail("input solve's dfx:Cmodel is '" + cmodel
                + "'; expected hemisphere or skydome (or give cmodel=)");
        }
    }
    const SkyModel model = cmodel == "skydome" ? SkyModel::Skydome : SkyModel::Hemisphere;

    // 2. The stroke pixels' normals.
    ImageBuf t0, t1;
    const ImageBuf& proxy = as_float_local(proxy_in, t0);
    const ImageBuf& solve = as_float_local(solve_in, t1);
    const int W = proxy.spec().width, H = proxy.spec().height;
    const int pn = proxy.spec().nchannels, sn = solve.spec().nchannels;
    const float* pp = static_cast<const float*>(proxy.localpixels());
    const float* sp = static_cast<const float*>(solve.localpixels());
    std::vector<V3d> normals;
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
    if (strokes == 0)
        return ctx.fail("input solve has no stroke pixels (stroke.mask is 0 everywhere)");
    if (off_proxy)
        ctx.warn(std::to_string(off_proxy) + " of " + std::to_string(strokes)
            + " stroke pixels lie outside the proxy (A = 0) and were ignored");
    if (bad_normal)
        ctx.warn(std::to_string(bad_normal)
            + " stroke pixels have NaN, infinite or zero proxy normals and were ignored");
    if (renormalised)
        ctx.warn(std::to_string(renormalised)
            + " stroke pixels have non-unit proxy normals (|N| off by > 1e-3); normalised");
    if (normals.empty())
        return ctx.fail("no usable stroke pixel: all " + std::to_string(strokes)
            + " lie outside the proxy or have invalid normals");
    ctx.report_progress(0.1);

    // 3. The panorama: float, finite, non-negative; rotated by yaw.
    ImageBuf pano;
    pano.copy(pano_in, OIIO::TypeFloat);
    {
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
            ctx.warn("input panorama has " + std::to_string(nonfinite)
                + " NaN/Inf texel values; set to 0 (in the fit and the output)");
        if (negative)
            ctx.warn("input panorama has " + std::to_string(negative)
                + " negative texel values (down to " + std::to_string(most_negative)
                + "); clamped to 0");
    }
    const double yaw = params.get_float("yaw") * k_pi / 180.0;
    if (yaw != 0.0) {
        ImageBuf rotated;
        rotate_latlong(rotated, pano, yaw, ctx.nthreads);
        pano = std::move(rotated);
    }
    ctx.report_progress(0.3);

    // 4. The sun disc to leave out.
    double exclude_radius = 0;
    V3d sun(0, 1, 0);
    if (params.get_bool("exclude_sun")) {
        exclude_radius = params.get_float("sun_radius") * k_pi / 180.0;
        std::vector<float> v;
        if (params.has("sundir")) {
            v = params.get_floats("sundir");
            sun = V3d(v[0], v[1], v[2]);
        } else if (params.get_string("sun_source") == "solve") {
            if (!get_float_array(solve_in.spec(), "dfx:sundir", v, 3))
                return ctx.fail("sun_source=solve but the solve has no dfx:sundir metadata");
            sun = V3d(v[0], v[1], v[2]);
        } else {
            sun = brightest_direction(pano);
        }
        if (!(sun.length() > 1e-9) || !std::isfinite(sun.length()))
            return ctx.fail("the sun direction to exclude is zero or not finite");
        sun.normalize();
        std::ostringstream s;
        s << "excluding the sun disc at (" << sun.x << ", " << sun.y << ", " << sun.z
          << "), radius " << params.get_float("sun_radius") << "°";
        ctx.info(s.str());
    }

    // 5. Project, fit, scale.
    ShProjection projection;
    std::string why;
    LightExtraction extraction;
    const bool split = params.get_bool("lights");
    if (split) {
        extraction.threshold = params.get_float("light_threshold");
        extraction.cluster_degrees = params.get_float("light_cluster");
        extraction.max_lights = params.get_int("max_lights");
    }
    if (!sh_project(pano, projection, &why, sun, exclude_radius, ctx.nthreads, extraction))
        return ctx.fail("input panorama: " + why);
    if (exclude_radius > 0 && projection.excluded_texels == 0)
        ctx.warn("exclude_sun: no texel lies within sun_radius of the sun direction");
    if (split) {
        std::ostringstream s;
        s << projection.lights.size() << " directional light(s) from " << projection.light_texels
          << " texel(s) with luminance > " << extraction.threshold << " x mean "
          << projection.mean_luminance;
        if (projection.dropped_cells)
            s << "; " << projection.dropped_cells
              << " weaker bright cell(s) left in the SH part (max_lights)";
        ctx.info(s.str());
    }
    ctx.report_progress(0.7);
    RescaleFit fit;
    if (!fit_mu(projection.residual, projection.lights, normals, l_env, model, fit, &why))
        return ctx.fail(why);
    for (int c = 0; c < 3; ++c)
        if (fit.mu[c] == 0.0)
            ctx.warn(std::string("μ = 0 in channel ") + "RGB"[c] + ": L_env is 0 there");
    {
        std::ostringstream s;
        s << "mu = (" << fit.mu.x << ", " << fit.mu.y << ", " << fit.mu.z << ") over " << fit.pixels
          << " stroke pixels, relative rms residual " << fit.relative_rms;
        ctx.info(s.str());
    }

    ImageBuf dst;
    const float mu[3] = { float(fit.mu.x), float(fit.mu.y), float(fit.mu.z) };
    std::vector<float> scale(pano.spec().nchannels, 1.0f);
    std::copy(mu, mu + 3, scale.begin());
    if (!OIIO::ImageBufAlgo::mul(dst, pano, scale, {}, ctx.nthreads))
        return ctx.fail("scaling the panorama: " + dst.geterror());
    OIIO::ImageSpec& out = dst.specmod();
    set_float_array(out, "dfx:mu", { mu[0], mu[1], mu[2] });
    std::vector<float> sh9;
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c)
            sh9.push_back(float(projection.coeffs[k][c] * fit.mu[c]));
    set_float_array(out, "dfx:sh9", sh9);
    std::vector<float> sh9_residual;
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c)
            sh9_residual.push_back(float(projection.residual[k][c] * fit.mu[c]));
    set_float_array(out, "dfx:sh9_residual", sh9_residual);
    out.attribute("dfx:bright_lights", int(projection.lights.size()));
    out.attribute("dfx:bright_texels", int(projection.light_texels));
    out.attribute("dfx:light_threshold", split ? float(extraction.threshold) : 0.0f);
    if (!projection.lights.empty()) {
        std::vector<float> dirs, power;
        for (const DirectionalLight& l : projection.lights)
            for (int c = 0; c < 3; ++c) {
                dirs.push_back(float(l.dir[c]));
                power.push_back(float(l.power[c] * fit.mu[c]));
            }
        set_float_array(out, "dfx:bright_light_dirs", dirs);
        set_float_array(out, "dfx:bright_light_power", power);
    }
    out.attribute("dfx:yaw", params.get_float("yaw"));
    out.attribute("dfx:sh9_sun_excluded", exclude_radius > 0 ? 1 : 0);
    set_float_array(out, "dfx:Lenv", { float(l_env.x), float(l_env.y), float(l_env.z) });
    for (const char* name : { "dfx:Esun", "dfx:sundir" }) {
        std::vector<float> v;
        if (get_float_array(solve_in.spec(), name, v, 3))
            set_float_array(out, name, v);
    }
    out.attribute("dfx:Cmodel", cmodel);
    ctx.report_progress(1.0);
    outputs = { Item::colour(std::move(dst), inputs[2].colorspace, "shrescale") };
    return true;
}

} // namespace dfx
