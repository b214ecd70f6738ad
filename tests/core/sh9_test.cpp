// SPDX-License-Identifier: Apache-2.0
// dfx/sh9.h against brute-force numerical integration, for all nine
// coefficients (not only the constant band): the projection of a lat-long map,
// the orthonormality of the basis, and the Ramamoorthi–Hanrahan irradiance.
#include <cmath>
#include <cstdio>
#include <functional>

#include <gtest/gtest.h>

#include <OpenImageIO/imagebuf.h>

#include <dfx/constants.h>
#include <dfx/latlong.h>
#include <dfx/sh9.h>

using Imath::V3d;
using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {

using Radiance = std::function<V3d(const V3d&)>;

/// A radiance with content in every band and a different mix per channel:
/// a polynomial of degree 2 in (x, y, z), so band-limited to l ≤ 2.
V3d
band_limited(const V3d& d)
{
    const double x = d.x, y = d.y, z = d.z;
    return V3d(1.0 + 0.5 * x - 0.3 * y + 0.2 * z + 0.7 * x * y - 0.4 * y * z + 0.25 * x * z
            + 0.3 * (x * x - y * y) + 0.2 * (3 * z * z - 1),
        0.8 - 0.2 * x + 0.6 * y - 0.1 * z + 0.3 * x * z + 0.15 * (x * x - y * y),
        0.6 + 0.1 * x + 0.1 * y + 0.5 * z - 0.35 * x * y + 0.45 * y * z - 0.1 * (3 * z * z - 1));
}

/// A W×H lat-long map holding `radiance` at each texel centre.
ImageBuf
latlong_map(int W, const Radiance& radiance)
{
    const int H = W / 2;
    ImageBuf map(ImageSpec(W, H, 3, OIIO::TypeFloat));
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            const V3d L = radiance(dfx::direction_from_latlong((j + 0.5) / W, (i + 0.5) / H));
            const float px[3] = { float(L.x), float(L.y), float(L.z) };
            map.setpixel(j, i, px, 3);
        }
    return map;
}

/// Brute force: ∫ L Y_k dΩ of the map taken as constant per texel, by an
/// S×S midpoint rule inside every texel (each sub-cell weighted by its exact
/// solid angle, (2π/(W·S))·Δcos θ).
dfx::Sh9
brute_force_projection(const ImageBuf& map, int S)
{
    const int W = map.spec().width, H = map.spec().height;
    dfx::Sh9 sum = dfx::sh9_zero();
    for (int i = 0; i < H; ++i)
        for (int b = 0; b < S; ++b) {
            const double t0 = (i + double(b) / S) / H, t1 = (i + double(b + 1) / S) / H;
            const double d_omega = (2.0 * dfx::k_pi / (double(W) * S))
                * (std::cos(dfx::k_pi * t0) - std::cos(dfx::k_pi * t1));
            for (int j = 0; j < W; ++j) {
                float px[3];
                map.getpixel(j, i, px, 3);
                for (int a = 0; a < S; ++a) {
                    const double s = (j + (a + 0.5) / S) / W;
                    const auto y = dfx::sh9_basis(dfx::direction_from_latlong(s, 0.5 * (t0 + t1)));
                    for (int k = 0; k < 9; ++k)
                        sum[k] += V3d(px[0], px[1], px[2]) * (y[k] * d_omega);
                }
            }
        }
    return sum;
}

/// Brute force irradiance of a radiance function: ∫ L(ω) max(0, n·ω) dΩ on a
/// fine (θ, φ) midpoint grid (N × 2N cells, exact cell solid angles).
V3d
brute_force_irradiance(const Radiance& radiance, const V3d& n, int N)
{
    V3d sum(0.0);
    for (int i = 0; i < N; ++i) {
        const double t0 = double(i) / N, t1 = double(i + 1) / N;
        const double d_omega
            = (2.0 * dfx::k_pi / (2.0 * N)) * (std::cos(dfx::k_pi * t0) - std::cos(dfx::k_pi * t1));
        for (int j = 0; j < 2 * N; ++j) {
            const V3d w = dfx::direction_from_latlong((j + 0.5) / (2.0 * N), 0.5 * (t0 + t1));
            const double c = n.dot(w);
            if (c > 0)
                sum += radiance(w) * (c * d_omega);
        }
    }
    return sum;
}

double
worst_difference(const dfx::Sh9& a, const dfx::Sh9& b)
{
    double worst = 0;
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(a[k][c] - b[k][c]));
    return worst;
}

} // namespace

// Oracle: the same texels integrated by a 24×24 midpoint rule per texel. The
// exact per-texel integration (sh9_project) and the midpoint rule differ by the
// rule's O(1/S²) error and float block sums: 3e-6 measured, 2e-5 allowed
// (coefficients of order 1).
TEST(Sh9, ProjectionEqualsBruteForceIntegrationForAllNineCoefficients)
{
    const ImageBuf map = latlong_map(64, band_limited);
    dfx::Sh9 exact;
    std::string why;
    ASSERT_TRUE(dfx::sh9_project(map, exact, &why)) << why;
    const dfx::Sh9 brute = brute_force_projection(map, 24);
    std::printf(
        "sh9_project vs brute force: worst |difference| %.3g\n", worst_difference(exact, brute));
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(exact[k][c], brute[k][c], 2e-5) << "coefficient " << k << " channel " << c;
    // Every band carries signal here (the test would be vacuous otherwise).
    for (int k = 1; k < 9; ++k)
        EXPECT_GT(std::abs(exact[k][0]) + std::abs(exact[k][1]) + std::abs(exact[k][2]), 0.05)
            << "coefficient " << k;
}

// Oracle: orthonormality, ∫ Y_j Y_k dΩ = δ_jk. A map holding Y_j projects to
// the j-th unit vector up to the map's texel discretisation (O(1/H²): 2e-3 at
// 512×256).
TEST(Sh9, BasisIsOrthonormal)
{
    for (int j = 0; j < 9; ++j) {
        const ImageBuf map
            = latlong_map(512, [j](const V3d& d) { return V3d(dfx::sh9_basis(d)[j]); });
        dfx::Sh9 coeffs;
        ASSERT_TRUE(dfx::sh9_project(map, coeffs, nullptr));
        for (int k = 0; k < 9; ++k)
            EXPECT_NEAR(coeffs[k].x, j == k ? 1.0 : 0.0, 2e-3) << "Y" << j << " onto Y" << k;
    }
}

// Oracle: for a radiance band-limited to l ≤ 2 the R&H formula is exact
// (the clamped cosine's higher bands meet no radiance), so E(n) from the
// projected coefficients equals the brute-force ∫ L max(0, n·ω) dΩ. Tolerance
// 1e-4 (3e-5 measured, E ≈ 1–4): the map's texel discretisation and the
// 400×800 quadrature's error at the terminator.
TEST(Sh9, IrradianceEqualsBruteForceForABandLimitedSky)
{
    const ImageBuf map = latlong_map(512, band_limited);
    dfx::Sh9 coeffs;
    ASSERT_TRUE(dfx::sh9_project(map, coeffs, nullptr));
    const V3d normals[] = { V3d(0, 1, 0), V3d(0, -1, 0), V3d(1, 0, 0), V3d(0, 0, -1),
        V3d(1, 1, 1).normalized(), V3d(-0.3, 0.2, 0.9).normalized() };
    for (const V3d& n : normals) {
        const V3d sh = dfx::sh9_irradiance(coeffs, n);
        const V3d brute = brute_force_irradiance(band_limited, n, 400);
        std::printf("E(n) sh9 (%.6f %.6f %.6f) brute (%.6f %.6f %.6f)\n", sh.x, sh.y, sh.z, brute.x,
            brute.y, brute.z);
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(sh[c], brute[c], 1e-4) << "normal " << n << " channel " << c;
    }
}

// Oracle: a constant sky L projects to exactly (2√π L, 0, …, 0) (the texel
// integrals are exact, docs/design.md §3) and its irradiance is π L for any normal.
TEST(Sh9, ConstantSky)
{
    const ImageBuf map = latlong_map(64, [](const V3d&) { return V3d(0.5, 1.0, 2.0); });
    dfx::Sh9 coeffs;
    ASSERT_TRUE(dfx::sh9_project(map, coeffs, nullptr));
    const double two_sqrt_pi = 2.0 * std::sqrt(dfx::k_pi);
    EXPECT_NEAR(coeffs[0].y, two_sqrt_pi, 1e-6);
    for (int k = 1; k < 9; ++k)
        EXPECT_NEAR(coeffs[k].length(), 0.0, 1e-6) << k;
    EXPECT_NEAR(dfx::sh9_irradiance(coeffs, V3d(0.6, 0.8, 0)).z, 2.0 * dfx::k_pi, 1e-5);
}

TEST(Sh9, RejectsAMapThatIsNotLatLong)
{
    ImageBuf square(ImageSpec(32, 32, 3, OIIO::TypeFloat));
    dfx::Sh9 coeffs;
    std::string why;
    EXPECT_FALSE(dfx::sh9_project(square, coeffs, &why));
    EXPECT_NE(why.find("2:1"), std::string::npos) << why;
}
