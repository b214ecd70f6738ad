// SPDX-License-Identifier: Apache-2.0
// Smooth dielectric interfaces (water, glass): exact unpolarised Fresnel
// reflectance, mirror reflection and Snell refraction with total internal
// reflection (docs/design.md §4). Templates on the scalar and vector type so a
// float renderer and a double one share the same formulas.
#pragma once

#include <algorithm>
#include <cmath>

namespace dfx {

/// Fraction of light reflected at a smooth dielectric interface, unpolarised:
///   R = (r_∥² + r_⊥²) / 2,
///   r_∥ = (η_t cos θ_i − η_i cos θ_t) / (η_t cos θ_i + η_i cos θ_t),
///   r_⊥ = (η_i cos θ_i − η_t cos θ_t) / (η_i cos θ_i + η_t cos θ_t),
/// with η_i sin θ_i = η_t sin θ_t (Snell). `cos_i` is the cosine between the
/// reversed incident direction and the normal on the incident side (clamped
/// to [0, 1]); `eta_i`, `eta_t` the indices of the incident and transmitted
/// media. Returns 1 past the critical angle (total internal reflection).
template <class T>
inline T
fresnel_dielectric(T cos_i, T eta_i, T eta_t)
{
    cos_i = std::clamp(cos_i, T(0), T(1));
    const T sin_t = eta_i / eta_t * std::sqrt(std::max(T(0), T(1) - cos_i * cos_i));
    if (sin_t >= T(1))
        return T(1); // total internal reflection
    const T cos_t = std::sqrt(std::max(T(0), T(1) - sin_t * sin_t));
    const T r_par = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    const T r_perp = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    return T(0.5) * (r_par * r_par + r_perp * r_perp);
}

/// Mirror direction of `d` about the unit normal `n`: d − 2(d·n)n.
template <class V>
inline V
reflect(const V& d, const V& n)
{
    return d - 2 * d.dot(n) * n;
}

/// Snell's law: refract unit `d` through an interface whose unit normal `n`
/// faces the incident side (d·n < 0); `eta` = η_i / η_t. With cos θ_i = −d·n
/// and sin² θ_t = η² (1 − cos² θ_i):
///   t = η d + (η cos θ_i − cos θ_t) n, normalised.
/// Returns false (t untouched) on total internal reflection, sin² θ_t ≥ 1.
template <class V, class T>
inline bool
refract(const V& d, const V& n, T eta, V& t)
{
    const T cos_i = -d.dot(n);
    const T sin2_t = eta * eta * std::max(T(0), T(1) - cos_i * cos_i);
    if (sin2_t >= T(1))
        return false;
    const T cos_t = std::sqrt(T(1) - sin2_t);
    t = eta * d + (eta * cos_i - cos_t) * n;
    t.normalize();
    return true;
}

} // namespace dfx
