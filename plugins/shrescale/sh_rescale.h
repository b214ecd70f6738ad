// SPDX-License-Identifier: Apache-2.0
// SHRescale (paper §4.5): rescale a new HDR panorama so that its irradiance on
// the stroke pixels matches the sky light recovered from the photo.
//
//   1. Project the lat-long panorama on the 9 real SH basis functions (l ≤ 2),
//      with the exact solid angle of each texel row (latlong.h):
//        L_k = Σ_texels L(ω) Y_k(ω) ΔΩ_row
//   2. Irradiance by Ramamoorthi & Hanrahan's closed form (their eq. 13):
//        E'(n) = c1 L22 (x²−y²) + c3 L20 z² + c4 L00 − c5 L20
//              + 2c1 (L2−2 xy + L21 xz + L2−1 yz) + 2c2 (L11 x + L1−1 y + L10 z)
//      clamped at 0 (an order-2 fit of a high-contrast map can ring negative).
//   3. Per channel, closed-form least squares over the stroke pixels p ∈ Φ:
//        μ = argmin Σ (μ E'(n_p) − C_p L_env)² = Σ E'(n_p) C_p L_env / Σ E'(n_p)²
//      with C_p = π (hemisphere) or π(1 + n_p·up)/2 (skydome), DESIGN.md §2.
//   4. Output: the (optionally yaw-rotated) panorama × μ, with dfx:mu and
//      dfx:sh9 (the rescaled map's coefficients, coefficient-major RGB).
//
// The basis is evaluated on world (x, y, z) directly (+Y up), the storage order
// is [L00, L1−1, L10, L11, L2−2, L2−1, L20, L21, L22] (prefilter.c, Blender).
#pragma once

#include <array>
#include <string>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>

namespace dfx {

/// 9 SH coefficients × RGB, coefficient-major.
using Sh9 = std::array<Imath::V3d, 9>;

/// The 9 real SH basis functions at a unit direction (no Condon–Shortley phase).
std::array<double, 9> sh_basis(const Imath::V3d& dir);

/// Irradiance E'(n) (RGB) of the SH-projected radiance at unit normal n
/// (R&H 2001 eq. 13), not clamped.
Imath::V3d sh_irradiance(const Sh9& coeffs, const Imath::V3d& n);

struct ShProjection {
    ShProjection() { coeffs.fill(Imath::V3d(0.0)); } // Imath vectors do not zero themselves
    Sh9 coeffs;
    long excluded_texels = 0; ///< texels inside the sun disc (when excluded)
};

/// Project a lat-long panorama (≥ 3 float channels, W = 2H; first 3 used)
/// onto the SH basis. Texels whose direction lies within `exclude_radius`
/// radians of `exclude_dir` are left out (exclude_radius ≤ 0: none). The
/// result is deterministic for any thread count (rows are summed in order).
bool sh_project(const OIIO::ImageBuf& panorama, ShProjection& out, std::string* error,
    const Imath::V3d& exclude_dir = Imath::V3d(0, 1, 0), double exclude_radius = 0,
    int nthreads = 0);

/// Rotate a lat-long panorama about +Y by `yaw_radians` (latlong.h's
/// convention: what was seen at d is seen at R_y(yaw)·d), linear interpolation
/// along rows (exact column shift when yaw is a multiple of 2π/W).
bool rotate_latlong(
    OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, double yaw_radians, int nthreads = 0);

/// Direction of the brightest texel (Rec.709 luminance of the 3×3 box mean).
Imath::V3d brightest_direction(const OIIO::ImageBuf& panorama);

/// C_p models of DESIGN.md §2.
enum class SkyModel { Hemisphere, Skydome };

/// Inputs of the fit: the stroke pixels' unit normals and C_p·L_env.
struct RescaleFit {
    Imath::V3d mu;
    double relative_rms = 0; ///< ‖μE' − C L‖ / ‖C L‖ over the strokes (all channels)
    long pixels = 0;
};

/// μ per channel (closed form). Fails when a channel has Σ E'² = 0.
bool fit_mu(const Sh9& coeffs, const std::vector<Imath::V3d>& normals, const Imath::V3d& l_env,
    SkyModel model, RescaleFit& fit, std::string* error);

/// The registry entry.
class ShRescaleOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
