// SPDX-License-Identifier: Apache-2.0
// Numbers every operator shares, defined once (docs/design.md §1).
#pragma once

namespace dfx {

/// π to double precision.
constexpr double k_pi = 3.14159265358979323846;
/// 1/π, the Lambertian normalisation (radiance = albedo/π · irradiance).
constexpr double k_inv_pi = 1.0 / k_pi;

/// Rec. 709 / sRGB luminance weights of linear R, G, B (sum 1).
constexpr double k_rec709_luminance[3] = { 0.2126, 0.7152, 0.0722 };

/// Refractive index of water at visible wavelengths (20 °C), the droplets' default.
constexpr double k_ior_water = 1.333;

} // namespace dfx
