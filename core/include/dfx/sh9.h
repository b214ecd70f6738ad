// SPDX-License-Identifier: Apache-2.0
// Real spherical harmonics of order l ≤ 2 (9 functions): the basis, the
// projection of a lat-long panorama and the Ramamoorthi–Hanrahan irradiance
// (docs/design.md §3).
//
// The basis is evaluated on the world (x, y, z) of a unit direction (+Y up),
// without the Condon–Shortley phase, stored in the order
//   [L00, L1−1, L10, L11, L2−2, L2−1, L20, L21, L22]
// (Ramamoorthi & Hanrahan 2001, "An efficient representation for irradiance
// environment maps", and their prefilter.c). Projection and evaluation use the
// same (x, y, z), so any frame works as long as both agree.
//
// Irradiance, R&H eq. 13 (the clamped-cosine kernel's A_0 = π, A_1 = 2π/3,
// A_2 = π/4 folded into c1..c5):
//   E(n) = c1 L22 (x²−y²) + c3 L20 z² + c4 L00 − c5 L20
//        + 2c1 (L2−2 xy + L21 xz + L2−1 yz) + 2c2 (L11 x + L1−1 y + L10 z)
#pragma once

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/simd.h>

#include <dfx/constants.h>

namespace dfx {

/// 9 SH coefficients × RGB, coefficient-major.
using Sh9 = std::array<Imath::V3d, 9>;

/// All nine coefficients zero (Imath vectors do not zero themselves).
inline Sh9
sh9_zero()
{
    Sh9 s;
    s.fill(Imath::V3d(0.0));
    return s;
}

// Basis constants, exact: Y00 = 1/(2√π), Y1m = √(3/4π)·{y, z, x},
// Y2−2 = ½√(15/π) xy, Y2−1 = ½√(15/π) yz, Y20 = ¼√(5/π)(3z²−1),
// Y21 = ½√(15/π) xz, Y22 = ¼√(15/π)(x²−y²).
inline const double k_sh_y00 = 0.5 / std::sqrt(k_pi);
inline const double k_sh_y1 = std::sqrt(3.0 / (4.0 * k_pi));
inline const double k_sh_y2 = 0.5 * std::sqrt(15.0 / k_pi);
inline const double k_sh_y20 = 0.25 * std::sqrt(5.0 / k_pi);
inline const double k_sh_y22 = 0.25 * std::sqrt(15.0 / k_pi);
// R&H eq. 13 constants: c1 = A_2·Y22, c2 = A_1·Y1/2, c3 = 3·A_2·Y20,
// c4 = A_0·Y00, c5 = A_2·Y20 with A_0 = π, A_1 = 2π/3, A_2 = π/4.
inline const double k_sh_c1 = (k_pi / 4.0) * k_sh_y22;
inline const double k_sh_c2 = (2.0 * k_pi / 3.0) * k_sh_y1 / 2.0;
inline const double k_sh_c3 = 3.0 * (k_pi / 4.0) * k_sh_y20;
inline const double k_sh_c4 = k_pi * k_sh_y00;
inline const double k_sh_c5 = (k_pi / 4.0) * k_sh_y20;

/// The 9 basis functions at a unit direction.
std::array<double, 9> sh9_basis(const Imath::V3d& dir);

/// Irradiance E(n) (RGB) of the radiance the coefficients describe, at unit
/// normal n (R&H eq. 13), not clamped: an order-2 fit of a high-contrast map
/// can ring below zero, and callers decide what to do about it.
Imath::V3d sh9_irradiance(const Sh9& coeffs, const Imath::V3d& n);

/// Project a lat-long panorama (≥ 3 float channels, W = 2H, latlong.h
/// convention; the first 3 channels are used) onto the basis:
///   L_k = Σ_texels ∫_texel L Y_k dΩ
/// with each texel taken as constant and every basis function integrated
/// exactly over it (the basis separates into a row and a column factor). A
/// constant map gives exactly (2√π L, 0, …, 0). Deterministic for any thread
/// count (rows are summed in order). False with `error` for a map that is not
/// 2:1 or has fewer than 3 channels.
bool sh9_project(const OIIO::ImageBuf& panorama, Sh9& coeffs, std::string* error, int nthreads = 0);

// ---------------------------------------------------------------------------
// The pieces of the exact projection, for callers that must leave texels out
// (SHRescale's sun disc and bright lights) but keep the same rounding.
// ---------------------------------------------------------------------------

/// Per-column factors of a W-wide lat-long map. A texel (row i, column j)
/// looks along (c·ex, y, c·ez) with c = cos(latitude), y = sin(latitude) of
/// the row and (ex, 0, ez) the column's direction on the equator. Over the
/// column's longitude range: ex, ez, ex², ex·ez are the exact means;
/// cx, cz the column centre's direction. `weights` interleaves ex, ez, ex²,
/// ex·ez as floats (one 4-lane load per texel).
struct Sh9Columns {
    std::vector<double> ex, ez, exx, exz, cx, cz;
    std::vector<float> weights;
};
Sh9Columns sh9_columns(int width);

/// Per-row factors: the texel solid angle dw = (2π/W)·Δy and the exact means
/// over the row's y range (dΩ = dφ dy) of y, y², c, c·y, c² (= 1 − y²); y, c
/// of the row centre.
struct Sh9Row {
    double dw, m_y, m_yy, m_c, m_cy, m_cc, y, c;
};
Sh9Row sh9_row(int row, int width, int height);

/// Sums over the texels of one row, per channel: Σ L, Σ L·ex, Σ L·ez,
/// Σ L·ex², Σ L·ex·ez.
struct Sh9RowSums {
    double s[5][3] = {};
};

/// Add (sign +1) or remove (−1) one texel (RGB at p, column j), in double.
void sh9_add_texel(Sh9RowSums& sums, const float* p, const Sh9Columns& columns, int j, double sign);

/// The nine coefficients (RGB, coefficient-major: 27 values) of one row from
/// its sums.
void sh9_row_coefficients(const Sh9Row& row, const Sh9RowSums& sums, std::array<double, 27>& out);

/// The fast path of a row: texels [j0, j1) of `row` (nch floats each; every
/// texel is read as 4 floats, the 4th ignored, so nch ≥ 4 or j1 < W), summed
/// in float into acc[5] (lanes R, G, B), with the per-channel maximum.
/// `weights` holds the 4 float weights of each column, indexed by j (pass
/// Sh9Columns::weights, or a pointer into it for a shifted copy). One
/// out-of-line copy, so every caller gets bit-identical block sums.
__attribute__((noinline)) void sh9_block_sums(const float* row, int nch, int j0, int j1,
    const float* weights, OIIO::simd::vfloat4 acc[5], OIIO::simd::vfloat4& max);
/// Add (sign +1) or remove (−1) a block's float sums into double row sums.
void sh9_add_block(Sh9RowSums& sums, const OIIO::simd::vfloat4 acc[5], double sign);

/// The texels per block of the fast path (float partial sums of 128 terms:
/// relative rounding ~1e-6, flushed into double after each block).
constexpr int k_sh9_block = 128;

/// Every texel of a row by the fast path: blocks of k_sh9_block texels in
/// float; with 3 channels the last texel (which has no 4th float) in double.
/// `block_luminance_bound`, when given, receives for each block an upper
/// bound of its texels' Rec. 709 luminance (Σ_c w_c max L_c).
void sh9_row_sums(const float* row, int width, int nch, const Sh9Columns& columns, Sh9RowSums& sums,
    float* block_luminance_bound = nullptr);
/// Blocks in a row of `width` texels with `nch` channels (for the bounds).
inline int
sh9_block_count(int width, int nch)
{
    const int last = nch == 3 ? width - 1 : width;
    return (last + k_sh9_block - 1) / k_sh9_block;
}

} // namespace dfx
