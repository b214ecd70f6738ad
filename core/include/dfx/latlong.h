// SPDX-License-Identifier: Apache-2.0
// The one mapping between world directions and lat-long panorama coordinates,
// used by SHRescale, the renderer and the tests (docs/design.md §1).
//
// Convention: OpenEXR / OIIO TextureSystem `latlong_up = "y"` — world +Y up;
//   s = atan2(-x, z) / 2π + 0.5,   t = 0.5 − atan2(y, hypot(z, x)) / π
// so row 0 (t = 0) is +Y, the image centre (0.5, 0.5) is +Z, s = 0.25 is +X
// and s = 0.75 is −X; the seam s = 0 / 1 is −Z.
// `yaw_radians` rotates the panorama about +Y: a texel seen at direction d
// without yaw is seen at R_y(yaw)·d with it.
#pragma once

#include <cmath>

#include <Imath/ImathVec.h>

#include <dfx/constants.h>

namespace dfx {

/// (s, t) in [0,1]² of a unit direction (world frame).
inline Imath::V2d
latlong_from_direction(const Imath::V3d& dir, double yaw_radians = 0.0)
{
    Imath::V3d d = dir;
    if (yaw_radians != 0.0) { // undo the panorama's rotation: R_y(−yaw)·d
        const double c = std::cos(yaw_radians), s = std::sin(yaw_radians);
        d = Imath::V3d(c * dir.x - s * dir.z, dir.y, s * dir.x + c * dir.z);
    }
    const double s_coord = std::atan2(-d.x, d.z) / (2.0 * k_pi) + 0.5;
    const double t_coord = 0.5 - std::atan2(d.y, std::hypot(d.z, d.x)) / k_pi;
    return Imath::V2d(s_coord, t_coord);
}

/// Unit world direction of panorama coordinates (s, t).
inline Imath::V3d
direction_from_latlong(double s, double t, double yaw_radians = 0.0)
{
    const double phi = 2.0 * k_pi * (s - 0.5); // longitude, 0 at +Z
    const double latitude = k_pi * (0.5 - t); // +π/2 at +Y
    const double c = std::cos(latitude);
    Imath::V3d d(-c * std::sin(phi), std::sin(latitude), c * std::cos(phi));
    if (yaw_radians != 0.0) { // R_y(yaw)·d
        const double cy = std::cos(yaw_radians), sy = std::sin(yaw_radians);
        d = Imath::V3d(cy * d.x + sy * d.z, d.y, -sy * d.x + cy * d.z);
    }
    return d;
}

/// Exact solid angle of one texel in row `row` of a W×H lat-long map:
/// ΔΩ = (2π/W)·(cos θ_top − cos θ_bottom), θ the polar angle from +Y. ΣΔΩ = 4π.
inline double
latlong_texel_solid_angle(int row, int width, int height)
{
    const double theta_top = k_pi * row / height;
    const double theta_bottom = k_pi * (row + 1) / height;
    return (2.0 * k_pi / width) * (std::cos(theta_top) - std::cos(theta_bottom));
}

} // namespace dfx
