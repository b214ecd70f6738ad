// SPDX-License-Identifier: Apache-2.0
#include <dfx/sh9.h>

#include <algorithm>

#include <OpenImageIO/parallel.h>

#include <dfx/latlong.h>

using Imath::V3d;
using OIIO::ImageBuf;

namespace dfx {

std::array<double, 9>
sh9_basis(const V3d& d)
{
    return { k_sh_y00, k_sh_y1 * d.y, k_sh_y1 * d.z, k_sh_y1 * d.x, k_sh_y2 * d.x * d.y,
        k_sh_y2 * d.y * d.z, k_sh_y20 * (3.0 * d.z * d.z - 1.0), k_sh_y2 * d.x * d.z,
        k_sh_y22 * (d.x * d.x - d.y * d.y) };
}

V3d
sh9_irradiance(const Sh9& L, const V3d& n)
{
    const double x = n.x, y = n.y, z = n.z;
    // R&H 2001 eq. 13, per channel.
    return k_sh_c1 * L[8] * (x * x - y * y) + k_sh_c3 * L[6] * z * z + k_sh_c4 * L[0]
        - k_sh_c5 * L[6] + 2.0 * k_sh_c1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z)
        + 2.0 * k_sh_c2 * (L[3] * x + L[1] * y + L[2] * z);
}

Sh9Columns
sh9_columns(int W)
{
    // Along a column φ increases with s and the equator direction is
    // (ex, ez) = (−sin φ, cos φ), so over the column's range Δφ:
    //   ∫ex dφ = Δez, ∫ez dφ = −Δex, ∫ex² dφ = Δφ/2 + Δ(ex·ez)/2,
    //   ∫ex·ez dφ = −Δ(ex²)/2 (docs/design.md §3.3).
    Sh9Columns c;
    c.ex.resize(W), c.ez.resize(W), c.exx.resize(W), c.exz.resize(W), c.cx.resize(W),
        c.cz.resize(W);
    const double dphi = 2.0 * k_pi / W;
    V3d left = direction_from_latlong(0.0, 0.5);
    for (int j = 0; j < W; ++j) {
        const V3d right = direction_from_latlong(double(j + 1) / W, 0.5);
        c.ex[j] = (right.z - left.z) / dphi;
        c.ez[j] = -(right.x - left.x) / dphi;
        c.exx[j] = 0.5 + 0.5 * (right.x * right.z - left.x * left.z) / dphi;
        c.exz[j] = -0.5 * (right.x * right.x - left.x * left.x) / dphi;
        left = right;
        // The column's centre direction on the equator.
        const V3d centre = direction_from_latlong((j + 0.5) / W, 0.5);
        c.cx[j] = centre.x, c.cz[j] = centre.z;
    }
    c.weights.resize(size_t(W) * 4);
    for (int j = 0; j < W; ++j) {
        c.weights[size_t(j) * 4 + 0] = float(c.ex[j]),
                                  c.weights[size_t(j) * 4 + 1] = float(c.ez[j]);
        c.weights[size_t(j) * 4 + 2] = float(c.exx[j]),
                                  c.weights[size_t(j) * 4 + 3] = float(c.exz[j]);
    }
    return c;
}

Sh9Row
sh9_row(int i, int W, int H)
{
    Sh9Row g;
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
    const V3d d_row = direction_from_latlong(0.5, (i + 0.5) / H);
    g.y = d_row.y, g.c = std::hypot(d_row.x, d_row.z);
    return g;
}

void
sh9_add_texel(Sh9RowSums& sums, const float* p, const Sh9Columns& columns, int j, double sign)
{
    const double w[5] = { 1.0, columns.ex[j], columns.ez[j], columns.exx[j], columns.exz[j] };
    for (int ch = 0; ch < 3; ++ch)
        for (int m = 0; m < 5; ++m)
            sums.s[m][ch] += sign * double(p[ch]) * w[m];
}

void
sh9_row_coefficients(const Sh9Row& g, const Sh9RowSums& sums, std::array<double, 27>& r)
{
    // Each basis function is a row factor (a mean over y) times a column sum.
    const auto& [s1, sx, sz, sxx, sxz] = sums.s;
    for (int ch = 0; ch < 3; ++ch) {
        const double szz = s1[ch] - sxx[ch]; // column means: ex² + ez² = 1
        r[0 * 3 + ch] = k_sh_y00 * s1[ch] * g.dw;
        r[1 * 3 + ch] = k_sh_y1 * g.m_y * s1[ch] * g.dw;
        r[2 * 3 + ch] = k_sh_y1 * g.m_c * sz[ch] * g.dw;
        r[3 * 3 + ch] = k_sh_y1 * g.m_c * sx[ch] * g.dw;
        r[4 * 3 + ch] = k_sh_y2 * g.m_cy * sx[ch] * g.dw;
        r[5 * 3 + ch] = k_sh_y2 * g.m_cy * sz[ch] * g.dw;
        r[6 * 3 + ch] = k_sh_y20 * (3.0 * g.m_cc * szz - s1[ch]) * g.dw;
        r[7 * 3 + ch] = k_sh_y2 * g.m_cc * sxz[ch] * g.dw;
        r[8 * 3 + ch] = k_sh_y22 * (g.m_cc * sxx[ch] - g.m_yy * s1[ch]) * g.dw;
    }
}

__attribute__((noinline)) void
sh9_block_sums(const float* row, int nch, int j0, int j1, const float* wts,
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

void
sh9_add_block(Sh9RowSums& sums, const OIIO::simd::vfloat4 acc[5], double sign)
{
    for (int m = 0; m < 5; ++m) {
        float t[4];
        acc[m].store(t);
        for (int ch = 0; ch < 3; ++ch)
            sums.s[m][ch] += sign * double(t[ch]);
    }
}

void
sh9_row_sums(const float* row, int W, int nch, const Sh9Columns& columns, Sh9RowSums& s, float* bb)
{
    const double wr = k_rec709_luminance[0], wg = k_rec709_luminance[1], wb = k_rec709_luminance[2];
    // Luminance bound of a block: Σ_c w_c max L_c ≥ every texel's luminance.
    auto bound_of = [&](const float mx[3]) { return wr * mx[0] + wg * mx[1] + wb * mx[2]; };
    const int last = (nch == 3) ? W - 1 : W;
    const int nblocks = sh9_block_count(W, nch);
    for (int b = 0; b < nblocks; ++b) {
        OIIO::simd::vfloat4 acc[5], amax;
        sh9_block_sums(row, nch, b * k_sh9_block, std::min(last, (b + 1) * k_sh9_block),
            columns.weights.data(), acc, amax);
        sh9_add_block(s, acc, 1.0);
        if (bb) {
            float mx[4];
            amax.store(mx);
            bb[b] = float(bound_of(mx));
        }
    }
    for (int j = last; j < W; ++j) {
        const float* p = row + size_t(j) * nch;
        sh9_add_texel(s, p, columns, j, 1.0);
        if (bb) {
            const float mx[3] = { p[0], p[1], p[2] };
            bb[nblocks - 1] = std::max(bb[nblocks - 1], float(bound_of(mx)));
        }
    }
}

bool
sh9_project(const ImageBuf& panorama, Sh9& coeffs, std::string* error, int nthreads)
{
    const OIIO::ImageSpec& spec = panorama.spec();
    const int W = spec.width, H = spec.height, nch = spec.nchannels;
    if (W <= 0 || H <= 0 || W != 2 * H || nch < 3) {
        if (error)
            *error = "panorama is " + std::to_string(W) + "x" + std::to_string(H) + " with "
                + std::to_string(nch)
                + " channels; a lat-long map must be 2:1 with at least 3 channels";
        return false;
    }
    ImageBuf tmp;
    const ImageBuf* pano = &panorama;
    if (spec.format != OIIO::TypeFloat || !panorama.localpixels()) {
        tmp.copy(panorama, OIIO::TypeFloat);
        pano = &tmp;
    }
    const float* pixels = static_cast<const float*>(pano->localpixels());
    const Sh9Columns columns = sh9_columns(W);
    std::vector<std::array<double, 27>> rows(H);
    OIIO::paropt par(nthreads);
    par.minitems(1); // rows are tasks however few there are
    OIIO::parallel_for(
        int64_t(0), int64_t(H),
        [&](int64_t i) {
            Sh9RowSums sums;
            sh9_row_sums(pixels + size_t(i) * W * nch, W, nch, columns, sums);
            sh9_row_coefficients(sh9_row(int(i), W, H), sums, rows[i]);
        },
        par);
    coeffs = sh9_zero();
    for (int i = 0; i < H; ++i) // in order: deterministic whatever the thread count
        for (int k = 0; k < 9; ++k)
            coeffs[k] += V3d(rows[i][k * 3], rows[i][k * 3 + 1], rows[i][k * 3 + 2]);
    return true;
}

} // namespace dfx
