// SPDX-License-Identifier: Apache-2.0
// The Young–Laplace pendant-drop profile (plugins/heightfield/README.md,
// HangingDropletGen): the axisymmetric free surface of water hanging under a
// solid, apex at the bottom, gravity along world −Y. Units: metres.
#pragma once

#include <string>
#include <vector>

namespace dfx {

/// Capillary length of water at 20 °C, √(γ/(ρg)) with γ = 72.8 mN/m, ρ = 998 kg/m³.
constexpr double k_water_capillary_length = 2.7e-3;

/// One point of the profile: arc length s from the apex, horizontal radius x,
/// height z above the apex, tangent angle φ from the horizontal (0 at the apex,
/// π/2 at the equator), volume V of the liquid below height z.
struct PendantPoint {
    double s = 0, x = 0, z = 0, phi = 0, volume = 0;
};

/// The profile from the apex (apex radius of curvature b) up to the tangent
/// angle phi_end, ℓ the capillary length: arc-length form of the Young–Laplace
/// equation with the hydrostatic pressure of a pendant drop,
///   dx/ds = cos φ, dz/ds = sin φ, dφ/ds = 2/b − z/ℓ² − sin φ / x, dV/ds = π x² sin φ,
/// started on its series x ≈ s, z ≈ s²/(2b), φ ≈ s/b and integrated by RK4 with
/// `steps` steps per b of arc length. False (profile kept up to where it
/// stopped) when φ stops growing before phi_end (no static drop: the weight
/// wins) or x returns to 0.
bool pendant_profile(double b, double capillary_length, double phi_end,
    std::vector<PendantPoint>& profile, int steps = 400);

/// The pendant profile of volume V ending at tangent angle phi_end (the
/// contact angle through the water): b by bisection on V(b), which grows from
/// 0 up to the detach limit. False with `why` when V exceeds the largest
/// volume a static profile of that end angle holds (reported as V_max and as
/// the Bond number Bo = (R/ℓ)² of the equal-volume sphere radius R).
bool pendant_for_volume(double volume, double capillary_length, double phi_end,
    std::vector<PendantPoint>& profile, double* apex_radius, std::string* why);

/// The largest volume a static pendant profile ending at phi_end holds, and
/// the apex radius b where it is reached (scan of b in ℓ units, then golden
/// section).
double pendant_max_volume(double capillary_length, double phi_end, double* apex_radius = nullptr);

} // namespace dfx
