// SPDX-License-Identifier: Apache-2.0
// dfx/sky_visibility.h against a closed form: a point on a horizontal floor at distance
// d from a long vertical wall of height h. The view factor from a horizontal element to
// an infinitely long wall (parallel to it, from the floor up to h) is
//   F = ½·(1 − d/√(d² + h²))
// (the cosine-weighted solid angle of the wall over π; e.g. Modest, Radiative Heat
// Transfer, the strip-to-plane configuration), so V = 1 − F, and a wall of constant
// radiance L sends the irradiance R = π·F·L. The wall here is 2·Z long with Z = 200·d:
// the finite length lowers F by O(d/Z) ≈ 0.5 %·F. K = 4096 stratified rays: the
// estimate's error is ~1/K^0.75 ≈ 2e-3. Tolerance 5e-3 on V and on R/π.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include <dfx/sky_visibility.h>

namespace {

constexpr double k_pi = 3.14159265358979323846;

// A 3-column "image": column 0 the floor edge at x = −d, column 1 the floor/wall corner
// at x = 0, column 2 the wall's top at height h; rows along z. Far from the origin (the
// proxy mesh breaks quads whose depths differ by more than 25 %).
dfx::ProxyPixels
floor_and_wall(double d, double h, double Z, int rows, std::vector<float>& radiance)
{
    dfx::ProxyPixels px;
    px.width = 3, px.height = rows;
    const size_t n = size_t(3) * rows;
    px.normal.assign(3 * n, 0.0f), px.position.assign(3 * n, 0.0f), px.coverage.assign(n, 1.0f);
    radiance.assign(3 * n, 0.0f);
    const double z0 = -5000.0;
    for (int y = 0; y < rows; ++y)
        for (int x = 0; x < 3; ++x) {
            const size_t i = size_t(y) * 3 + x;
            const double z = z0 - Z + 2.0 * Z * y / (rows - 1);
            const double P[3][3] = { { -d, 0, z }, { 0, 0, z }, { 0, h, z } };
            for (int c = 0; c < 3; ++c)
                px.position[3 * i + c] = float(P[x][c]);
            px.normal[3 * i + 1] = x < 2 ? 1.0f : 0.0f; // floor up, wall top facing −x
            if (x == 2)
                px.normal[3 * i] = -1.0f;
            for (int c = 0; c < 3; ++c)
                radiance[3 * i + c] = x == 0 ? 0.0f : 1.0f; // the wall's triangles: L = 1
        }
    return px;
}

} // namespace

TEST(SkyVisibility, FloorNextToAWallMatchesTheViewFactor)
{
    for (double h : { 0.5, 1.0, 3.0 }) {
        const double d = 1.0, Z = 200.0;
        std::vector<float> radiance;
        const dfx::ProxyPixels px = floor_and_wall(d, h, Z, 5, radiance);
        dfx::ProxyOccluder occ;
        std::string error;
        ASSERT_TRUE(occ.build(px, {}, error)) << error;
        EXPECT_EQ(occ.triangles(), size_t(2 * 2 * 4));
        float v;
        std::array<float, 3> r;
        int hits;
        occ.gather(0, 2, 4096, radiance.data(), v, r, hits);
        const double F = 0.5 * (1.0 - d / std::sqrt(d * d + h * h));
        std::printf("wall h = %.1f d: V %.5f (closed form %.5f), R/pi %.5f (F %.5f)\n", h, v,
            1.0 - F, r[0] / k_pi, F);
        EXPECT_NEAR(v, 1.0 - F, 5e-3) << "h = " << h;
        EXPECT_NEAR(r[0] / k_pi, F, 5e-3) << "h = " << h;
        EXPECT_EQ(hits, 4096 - int(std::lround(v * 4096)));
    }
}

TEST(SkyVisibility, OpenPlaneSeesTheWholeSkyAndThreadsDoNotMatter)
{
    std::vector<float> radiance;
    const dfx::ProxyPixels px = floor_and_wall(1.0, 1.0, 200.0, 9, radiance);
    dfx::ProxyOccluder occ;
    std::string error;
    ASSERT_TRUE(occ.build(px, {}, error)) << error;
    // The wall's top row faces −x over the floor: it sees the floor's triangles below.
    std::vector<int> pixels;
    for (int i = 0; i < 27; ++i)
        pixels.push_back(i);
    dfx::SkyVisibilityResult one, two;
    dfx::gather_sky_visibility(occ, pixels, 64, radiance.data(), one, 1);
    dfx::gather_sky_visibility(occ, pixels, 64, radiance.data(), two, 2);
    for (size_t j = 0; j < pixels.size(); ++j) {
        EXPECT_EQ(one.visibility[j], two.visibility[j]);
        EXPECT_EQ(one.bounce[j][0], two.bounce[j][0]);
    }
    EXPECT_EQ(one.hits, two.hits);
    EXPECT_GT(one.hits, 0);
    // A lone plane occludes nothing: V = 1 exactly, R = 0.
    dfx::ProxyPixels plane = px;
    for (int y = 0; y < plane.height; ++y) {
        const size_t i = size_t(y) * 3 + 2;
        plane.position[3 * i] = float(1.0), plane.position[3 * i + 1] = 0.0f;
        plane.normal[3 * i] = 0.0f, plane.normal[3 * i + 1] = 1.0f;
    }
    dfx::ProxyOccluder flat;
    ASSERT_TRUE(flat.build(plane, {}, error)) << error;
    dfx::SkyVisibilityResult open;
    dfx::gather_sky_visibility(flat, pixels, 256, radiance.data(), open, 2);
    for (size_t j = 0; j < pixels.size(); ++j) {
        EXPECT_EQ(open.visibility[j], 1.0f);
        EXPECT_EQ(open.bounce[j][1], 0.0f);
    }
}
