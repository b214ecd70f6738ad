// SPDX-License-Identifier: Apache-2.0
// dfx/optics.h against closed forms written differently: the Fresnel
// equations in angle form (Born & Wolf), Snell's law with angles, the mirror
// law by components.
#include <cmath>

#include <gtest/gtest.h>

#include <Imath/ImathVec.h>

#include <dfx/constants.h>
#include <dfx/optics.h>

using Imath::V3d;
using Imath::V3f;

// Oracle: R_s = sin²(θi−θt)/sin²(θi+θt), R_p = tan²(θi−θt)/tan²(θi+θt),
// R = (R_s+R_p)/2; normal incidence ((n−1)/(n+1))²; total internal reflection
// past asin(1/n). Tolerance 1e-12: both are closed forms in double.
TEST(Optics, FresnelMatchesTheAngleForm)
{
    const double n = dfx::k_ior_water;
    EXPECT_NEAR(dfx::fresnel_dielectric(1.0, 1.0, n), std::pow((n - 1) / (n + 1), 2), 1e-15);
    for (double deg : { 10.0, 30.0, 45.0, 60.0, 80.0 }) {
        const double ti = deg * dfx::k_pi / 180, tt = std::asin(std::sin(ti) / n);
        const double rs = std::pow(std::sin(ti - tt) / std::sin(ti + tt), 2);
        const double rp = std::pow(std::tan(ti - tt) / std::tan(ti + tt), 2);
        EXPECT_NEAR(dfx::fresnel_dielectric(std::cos(ti), 1.0, n), 0.5 * (rs + rp), 1e-12) << deg;
        // Reciprocity: the same interface crossed from the water side at θt.
        EXPECT_NEAR(dfx::fresnel_dielectric(std::cos(tt), n, 1.0), 0.5 * (rs + rp), 1e-12) << deg;
        // The float instance agrees to float precision.
        EXPECT_NEAR(
            dfx::fresnel_dielectric(float(std::cos(ti)), 1.0f, float(n)), 0.5 * (rs + rp), 1e-6)
            << deg;
    }
    const double critical = std::asin(1 / n);
    EXPECT_EQ(dfx::fresnel_dielectric(std::cos(critical + 1e-6), n, 1.0), 1.0);
    EXPECT_LT(dfx::fresnel_dielectric(std::cos(critical - 1e-3), n, 1.0), 1.0);
}

// Oracle: Snell with angles, sin θt = η sin θi, the refracted ray in the plane
// of incidence; tolerance 1e-12 (double closed forms).
TEST(Optics, RefractionFollowsSnellsLawAndReportsTotalInternalReflection)
{
    const V3d n(0, 0, 1);
    for (double deg : { 0.0, 15.0, 40.0, 70.0, 89.0 }) {
        const double ti = deg * dfx::k_pi / 180;
        const V3d d(std::sin(ti), 0, -std::cos(ti));
        V3d t;
        ASSERT_TRUE(dfx::refract(d, n, 1.0 / dfx::k_ior_water, t)) << deg;
        const double tt = std::asin(std::sin(ti) / dfx::k_ior_water);
        EXPECT_NEAR(t.x, std::sin(tt), 1e-12) << deg;
        EXPECT_NEAR(t.y, 0.0, 1e-15) << deg;
        EXPECT_NEAR(t.z, -std::cos(tt), 1e-12) << deg;
        EXPECT_NEAR(t.length(), 1.0, 1e-15) << deg;
    }
    // From water into air past the critical angle: no transmitted ray.
    const double past = std::asin(1 / dfx::k_ior_water) + 1e-4;
    const V3d d(std::sin(past), 0, -std::cos(past));
    V3d t(7, 7, 7);
    EXPECT_FALSE(dfx::refract(d, n, dfx::k_ior_water, t));
    EXPECT_EQ(t, V3d(7, 7, 7)) << "t is left untouched on total internal reflection";
    // The float instance.
    V3f tf;
    EXPECT_TRUE(dfx::refract(V3f(0.6f, 0, -0.8f), V3f(0, 0, 1), 1.0f / 1.333f, tf));
    EXPECT_NEAR(tf.x, 0.6 / 1.333, 1e-6);
}

// Oracle: the mirror law by components — the tangential part is kept, the
// normal part reversed.
TEST(Optics, ReflectionKeepsTheTangentialPartAndFlipsTheNormalPart)
{
    const V3d n = V3d(1, 2, 2).normalized();
    const V3d d = V3d(0.3, -0.9, 0.1).normalized();
    const V3d r = dfx::reflect(d, n);
    const V3d d_normal = d.dot(n) * n, d_tangent = d - d_normal;
    EXPECT_NEAR((r - (d_tangent - d_normal)).length(), 0.0, 1e-15);
    EXPECT_NEAR(r.length(), 1.0, 1e-15);
}
