// SPDX-License-Identifier: Apache-2.0
// Small, pure building blocks of the droplet renderer: exact unpolarised
// dielectric Fresnel, Snell refraction with total internal reflection, the
// Wächter–Binder robust ray offset, counter-based random numbers and the
// Ramamoorthi–Hanrahan SH irradiance. Header-only so the tests use the very
// same functions the renderer does (../shared/notes/tech-research.md §1, §5).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include <Imath/ImathVec.h>

namespace dfx::render {

using V3f = Imath::V3f;

constexpr float k_pi_f = 3.14159265358979323846f;

/// Fraction of light reflected at a smooth dielectric interface, unpolarised:
/// R = (R_par² + R_perp²) / 2 (Fresnel equations, pbrt-v3 FrDielectric).
/// `cos_i` = cosine between the incident direction (reversed) and the normal
/// on the incident side, `eta_i` / `eta_t` the refractive indices of the
/// incident and transmitted media. Returns 1 past the critical angle (TIR).
inline float
fresnel_dielectric(float cos_i, float eta_i, float eta_t)
{
    cos_i = std::clamp(cos_i, 0.0f, 1.0f);
    const float sin_i = std::sqrt(std::max(0.0f, 1.0f - cos_i * cos_i));
    const float sin_t = eta_i / eta_t * sin_i;
    if (sin_t >= 1.0f)
        return 1.0f;  // total internal reflection
    const float cos_t = std::sqrt(std::max(0.0f, 1.0f - sin_t * sin_t));
    const float r_par = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    const float r_perp = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    return 0.5f * (r_par * r_par + r_perp * r_perp);
}

/// Mirror direction of `d` about the unit normal `n`.
inline V3f
reflect(const V3f& d, const V3f& n)
{
    return d - 2.0f * d.dot(n) * n;
}

/// Snell's law: refract unit `d` through the interface with unit normal `n`
/// facing the incident side (d·n < 0), eta = eta_i / eta_t. Returns false on
/// total internal reflection.
inline bool
refract(const V3f& d, const V3f& n, float eta, V3f& t)
{
    const float cos_i = -d.dot(n);
    const float k = 1.0f - eta * eta * (1.0f - cos_i * cos_i);
    if (k < 0.0f)
        return false;
    t = eta * d + (eta * cos_i - std::sqrt(k)) * n;
    t.normalize();
    return true;
}

/// Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection"
/// (Ray Tracing Gems ch. 6): move `p` off the surface along the geometric
/// normal `n` (pointing to the side the new ray leaves from) by a few ULPs,
/// or by a fixed epsilon near the origin where ULPs are tiny.
inline V3f
offset_ray_origin(const V3f& p, const V3f& n)
{
    constexpr float origin = 1.0f / 32.0f, float_scale = 1.0f / 65536.0f, int_scale = 256.0f;
    V3f out;
    for (int c = 0; c < 3; ++c) {
        const int offset = int(int_scale * n[c]);
        int32_t bits;
        std::memcpy(&bits, &p[c], sizeof bits);
        bits += (p[c] < 0.0f) ? -offset : offset;
        float moved;
        std::memcpy(&moved, &bits, sizeof moved);
        out[c] = std::fabs(p[c]) < origin ? p[c] + float_scale * n[c] : moved;
    }
    return out;
}

/// Counter-based random numbers: a pure function of (seed, stream, index,
/// dimension), so a pixel's samples do not depend on which thread draws them
/// (DESIGN.md §2 determinism). SplitMix64-style finaliser on a combined key.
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

inline float
random01(uint64_t seed, uint64_t stream, uint64_t index, uint32_t dimension)
{
    uint64_t h = mix64(seed * 0x9e3779b97f4a7c15ULL + 0x632be59bd9b4e019ULL);
    h = mix64(h ^ (stream * 0xd1b54a32d192ed03ULL));
    h = mix64(h ^ (index * 0x8cb92ba72f3d8dd7ULL));
    h = mix64(h ^ (uint64_t(dimension) * 0xa0761d6478bd642fULL + 1));
    return float(h >> 40) * (1.0f / 16777216.0f);  // 24 bits: [0, 1)
}

/// An orthonormal basis (t, b) around unit n (Duff et al. 2017, branchless).
inline void
make_basis(const V3f& n, V3f& t, V3f& b)
{
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float bb = n.x * n.y * a;
    t = V3f(1.0f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
    b = V3f(bb, sign + n.y * n.y * a, -n.y);
}

/// Cosine-weighted direction about unit n from (u1, u2) ∈ [0,1)²; pdf = cos θ / π.
inline V3f
sample_cosine(const V3f& n, float u1, float u2)
{
    const float r = std::sqrt(u1), phi = 2.0f * k_pi_f * u2;
    V3f t, b;
    make_basis(n, t, b);
    const float z = std::sqrt(std::max(0.0f, 1.0f - u1));
    return (r * std::cos(phi)) * t + (r * std::sin(phi)) * b + z * n;
}

/// Uniform direction inside the cone of half-angle `half_angle` about unit d.
inline V3f
sample_cone(const V3f& d, float half_angle, float u1, float u2)
{
    if (half_angle <= 0.0f)
        return d;
    const float cos_max = std::cos(half_angle);
    const float cos_t = 1.0f - u1 * (1.0f - cos_max);
    const float sin_t = std::sqrt(std::max(0.0f, 1.0f - cos_t * cos_t));
    const float phi = 2.0f * k_pi_f * u2;
    V3f t, b;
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

// --- Spherical-harmonic irradiance (Ramamoorthi & Hanrahan 2001) --------------
// Real SH, l ≤ 2, evaluated on the world coordinates (x, y, z) of a unit
// direction; order [L00, L1-1, L10, L11, L2-2, L2-1, L20, L21, L22]
// (tech-research §1.1). Projection and evaluation use the same (x, y, z), so
// the frame does not matter (§1.4).
inline void
sh9_basis(const V3f& d, float out[9])
{
    const float x = d.x, y = d.y, z = d.z;
    out[0] = 0.282095f;
    out[1] = 0.488603f * y;
    out[2] = 0.488603f * z;
    out[3] = 0.488603f * x;
    out[4] = 1.092548f * x * y;
    out[5] = 1.092548f * y * z;
    out[6] = 0.315392f * (3.0f * z * z - 1.0f);
    out[7] = 1.092548f * x * z;
    out[8] = 0.546274f * (x * x - y * y);
}

/// Irradiance E(n) from 9 coefficients of one channel, paper eq. 13 of R&H:
/// E = c1 L22 (x²−y²) + c3 L20 z² + c4 L00 − c5 L20
///   + 2c1 (L2-2 xy + L21 xz + L2-1 yz) + 2c2 (L11 x + L1-1 y + L10 z).
inline float
sh9_irradiance(const float L[9], const V3f& n)
{
    constexpr float c1 = 0.429043f, c2 = 0.511664f, c3 = 0.743125f, c4 = 0.886227f,
                    c5 = 0.247708f;
    const float x = n.x, y = n.y, z = n.z;
    const float e = c1 * L[8] * (x * x - y * y) + c3 * L[6] * z * z + c4 * L[0] - c5 * L[6]
                    + 2.0f * c1 * (L[4] * x * y + L[7] * x * z + L[5] * y * z)
                    + 2.0f * c2 * (L[3] * x + L[1] * y + L[2] * z);
    return std::max(e, 0.0f);  // an order-2 fit can ring below zero (§1.3)
}

}  // namespace dfx::render
