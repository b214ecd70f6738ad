// SPDX-License-Identifier: Apache-2.0
// Deterministic sampling for the operators that ray trace (docs/design.md §4):
// counter-based random numbers (a pure function of seed, stream, index and
// dimension, so results do not depend on which thread draws them), an
// orthonormal basis, cosine-weighted and cone directions, the stratified
// Hammersley point set, and the overlap of two discs (angular footprints).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Imath/ImathVec.h>

namespace dfx {

/// π in single precision.
constexpr float k_pi_f = 3.14159265358979323846f;

/// SplitMix64-style finaliser.
inline uint64_t
mix64(uint64_t x)
{
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebULL;
    x ^= x >> 31;
    return x;
}

/// A number in [0, 1) (24 bits) from (seed, stream, index, dimension).
inline float
random01(uint64_t seed, uint64_t stream, uint64_t index, uint32_t dimension)
{
    uint64_t h = mix64(seed * 0x9e3779b97f4a7c15ULL + 0x632be59bd9b4e019ULL);
    h = mix64(h ^ (stream * 0xd1b54a32d192ed03ULL));
    h = mix64(h ^ (index * 0x8cb92ba72f3d8dd7ULL));
    h = mix64(h ^ (uint64_t(dimension) * 0xa0761d6478bd642fULL + 1));
    return float(h >> 40) * (1.0f / 16777216.0f);
}

/// An orthonormal basis (t, b) around unit n (Duff et al. 2017, branchless).
inline void
make_basis(const Imath::V3f& n, Imath::V3f& t, Imath::V3f& b)
{
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float bb = n.x * n.y * a;
    t = Imath::V3f(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
    b = Imath::V3f(bb, sign + n.y * n.y * a, -n.y);
}

/// Cosine-weighted direction about unit n from (u1, u2) ∈ [0,1)²; pdf = cos θ / π.
inline Imath::V3f
sample_cosine(const Imath::V3f& n, float u1, float u2)
{
    const float r = std::sqrt(u1), phi = 2.0f * k_pi_f * u2;
    Imath::V3f t, b;
    make_basis(n, t, b);
    const float z = std::sqrt(std::max(0.0f, 1.0f - u1));
    return (r * std::cos(phi)) * t + (r * std::sin(phi)) * b + z * n;
}

/// Uniform direction inside the cone of half-angle `half_angle` about unit d.
inline Imath::V3f
sample_cone(const Imath::V3f& d, float half_angle, float u1, float u2)
{
    if (half_angle <= 0.0f)
        return d;
    const float cos_max = std::cos(half_angle);
    const float cos_t = 1.0f - u1 * (1.0f - cos_max);
    const float sin_t = std::sqrt(std::max(0.0f, 1.0f - cos_t * cos_t));
    const float phi = 2.0f * k_pi_f * u2;
    Imath::V3f t, b;
    make_basis(d, t, b);
    return ((sin_t * std::cos(phi)) * t + (sin_t * std::sin(phi)) * b + cos_t * d).normalized();
}

/// Van der Corput radical inverse in base 2 of `i`: the second coordinate of
/// the Hammersley point set {((k + ½)/n, φ₂(k))}, which is stratified for any
/// n (each of n equal slices of either axis holds one point).
inline float
radical_inverse2(uint32_t i)
{
    i = (i << 16) | (i >> 16);
    i = ((i & 0x00ff00ffu) << 8) | ((i & 0xff00ff00u) >> 8);
    i = ((i & 0x0f0f0f0fu) << 4) | ((i & 0xf0f0f0f0u) >> 4);
    i = ((i & 0x33333333u) << 2) | ((i & 0xccccccccu) >> 2);
    i = ((i & 0x55555555u) << 1) | ((i & 0xaaaaaaaau) >> 1);
    return float(i >> 8) * (1.0f / 16777216.0f);
}

/// Point k of n of the Hammersley set rotated by (r1, r2) modulo 1
/// (Cranley–Patterson): a stratified set that differs from call to call.
inline void
hammersley_rotated(int k, int n, float r1, float r2, float& u1, float& u2)
{
    u1 = (float(k) + 0.5f) / float(n) + r1;
    u2 = radical_inverse2(uint32_t(k)) + r2;
    u1 -= std::floor(u1);
    u2 -= std::floor(u2);
}

/// The unit square onto the unit disc (Shirley–Chiu concentric map):
/// area-preserving, so strata of the square stay compact on the disc.
inline void
concentric_disc(float u1, float u2, float& x, float& y)
{
    const float dx = 2.0f * u1 - 1.0f, dy = 2.0f * u2 - 1.0f;
    float r = 0, phi = 0;
    if (std::fabs(dx) > std::fabs(dy))
        r = dx, phi = 0.25f * k_pi_f * (dy / dx);
    else if (dy != 0.0f)
        r = dy, phi = 0.5f * k_pi_f - 0.25f * k_pi_f * (dx / dy);
    x = r * std::cos(phi);
    y = r * std::sin(phi);
}

/// Area of the intersection of two discs of radii r1, r2 whose centres are d
/// apart (plane geometry; for small angular discs on the sphere it is their
/// overlap solid angle to second order).
inline float
disc_overlap_area(float r1, float r2, float d)
{
    if (d >= r1 + r2)
        return 0.0f;
    const float rmin = std::min(r1, r2);
    if (d <= std::fabs(r1 - r2))
        return k_pi_f * rmin * rmin;
    const float a1 = std::clamp((d * d + r1 * r1 - r2 * r2) / (2.0f * d * r1), -1.0f, 1.0f);
    const float a2 = std::clamp((d * d + r2 * r2 - r1 * r1) / (2.0f * d * r2), -1.0f, 1.0f);
    const float k = (-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2);
    return r1 * r1 * std::acos(a1) + r2 * r2 * std::acos(a2) - 0.5f * std::sqrt(std::max(0.0f, k));
}

} // namespace dfx
