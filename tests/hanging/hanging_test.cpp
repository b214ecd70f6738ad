// SPDX-License-Identifier: Apache-2.0
// --hanging: the paper's §5.1 model as docs/design.md §8.3 states it, and its placement.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>

#include <dfx/latlong.h>

#include "proxy_fixtures.h"
#include "hanging_droplets.h"

using namespace fixtures;

namespace {

constexpr int W = 200, H = 150;
constexpr double k_depth = 0.5;

OIIO::ImageBuf
front_plane(const std::function<bool(int, int)>& covered = nullptr)
{
    return make_proxy(W, H, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1)), covered);
}

std::string
write_temp(const std::string& name, const std::string& text)
{
    const std::string path = std::string(DFX_BUILD_DIR) + "/hanging_test_" + name;
    std::ofstream(path) << text;
    return path;
}

} // namespace

// Closed form (docs/design.md §8.3): r(0) = 0 (apex), r(π/3) = w·r/2 with
// w = 1 + (ε−1)/2 since asin(0) = 0, r(π/2) = r (ring, w = 1, asin(−1) = −π/2).
// Tolerance at π/2: cos(π/2) is 6e-17 in double, and asin's infinite slope at −1
// turns that into (r/π)·√(2·1.2e-16) ≈ 5e-9·r; 1e-7·r.
TEST(Hanging, LevelRadiusClosedForm)
{
    for (double eps : { 1.0, 1.2, 1.6, 2.0 }) {
        const double r = 3.0;
        EXPECT_NEAR(dfx::hanging_level_radius(r, 0.0, eps), 0.0, 1e-12);
        EXPECT_NEAR(
            dfx::hanging_level_radius(r, dfx::k_pi / 3, eps), (1 + (eps - 1) / 2) * r / 2, 1e-12);
        EXPECT_NEAR(dfx::hanging_level_radius(r, dfx::k_pi / 2, eps), r, 1e-7 * r);
    }
}

TEST(Hanging, VertexCountIsMnPlusOne)
{
    for (auto [m, n] :
        { std::pair { 32, 16 }, std::pair { 3, 1 }, std::pair { 7, 5 }, std::pair { 64, 40 } }) {
        dfx::TriangleMesh mesh;
        std::string why;
        ASSERT_TRUE(dfx::build_hanging_mesh(Imath::V3d(0), 1.0, 1.6, m, n, mesh, &why)) << why;
        EXPECT_EQ(mesh.positions.size(), size_t(m * n + 1));
        EXPECT_TRUE(dfx::is_watertight(mesh, &why)) << m << "x" << n << ": " << why;
        EXPECT_GT(dfx::signed_volume(mesh), 0.0);
        EXPECT_TRUE(normals_agree_with_faces(mesh, &why)) << why;
        EXPECT_EQ(mesh.contact_vertices.size(), size_t(m));
        EXPECT_EQ(mesh.crease_edges.size(), size_t(m));
    }
}

// The vertices are the model: level i at α_i = (π/2)(n−i+1)/n has depth
// r·cos α_i below the ring (along −Y) and radius r_i; the apex is r below.
TEST(Hanging, VerticesFollowTheModel)
{
    const int m = 12, n = 6;
    const double r = 2.0, eps = 1.3;
    const Imath::V3d attach(0.1, 0.2, -0.5);
    dfx::TriangleMesh mesh;
    ASSERT_TRUE(dfx::build_hanging_mesh(attach, r, eps, m, n, mesh, nullptr));
    for (int i = 1; i <= n; ++i) {
        const double alpha = 0.5 * dfx::k_pi * (n - i + 1) / n;
        for (int j = 0; j < m; ++j) {
            const Imath::V3d p = Imath::V3d(mesh.positions[size_t((i - 1) * m + j)]) - attach;
            EXPECT_NEAR(-p.y, r * std::cos(alpha), 1e-6);
            EXPECT_NEAR(std::hypot(p.x, p.z), dfx::hanging_level_radius(r, alpha, eps), 1e-6);
        }
    }
    const Imath::V3d apex(mesh.positions.back());
    EXPECT_NEAR((apex - attach).y, -r, 1e-6); // apex along gravity
    EXPECT_NEAR(apex.x, attach.x, 1e-6);
    EXPECT_NEAR(apex.z, attach.z, 1e-6);
}

// "The smaller ε, the longer the droplet": length L = r is fixed by the model,
// so elongation shows as a thinner body. Width = diameter of the cylinder of
// the same length and volume, 2·√(V/(πL)); L / width must grow strictly as ε
// falls (and so must L / (width at mid-depth)).
TEST(Hanging, SmallerEpsilonIsLonger)
{
    double previous = 0;
    for (double eps : { 2.0, 1.8, 1.6, 1.4, 1.2, 1.0 }) {
        dfx::TriangleMesh mesh;
        ASSERT_TRUE(dfx::build_hanging_mesh(Imath::V3d(0), 1.0, eps, 64, 48, mesh, nullptr));
        const double length = 1.0;
        const double width = 2.0 * std::sqrt(dfx::signed_volume(mesh) / (dfx::k_pi * length));
        EXPECT_GT(length / width, previous) << "eps " << eps;
        previous = length / width;
    }
}

TEST(Hanging, EpsilonOutsideRangeIsAnError)
{
    dfx::TriangleMesh mesh;
    std::string why;
    EXPECT_FALSE(dfx::build_hanging_mesh(Imath::V3d(0), 1.0, 0.99, 32, 16, mesh, &why));
    EXPECT_NE(why.find("outside [1, 2]"), std::string::npos) << why;
    EXPECT_FALSE(dfx::build_hanging_mesh(Imath::V3d(0), 1.0, 2.01, 32, 16, mesh, &why));
    std::vector<dfx::HangingPlacement> placements;
    EXPECT_FALSE(dfx::read_hanging_placements("10,20,5,2.5", {}, placements, &why));
    EXPECT_NE(why.find("epsilon = 2.5 is outside [1, 2]"), std::string::npos) << why;
}

TEST(HangingPlacements, JsonCsvAndInline)
{
    std::vector<dfx::HangingPlacement> p;
    std::string why;
    const std::string json = write_temp("a.json", R"({"droplets": [
        {"x": 10, "y": 20, "radius": 5},
        {"x": 30.5, "y": 40, "radius": 8, "epsilon": 1.2, "m": 16, "n": 8},
        {"x": 7, "y": 9, "volume": 4.5}]})");
    ASSERT_TRUE(dfx::read_hanging_placements(json, {}, p, &why)) << why;
    ASSERT_EQ(p.size(), 3u);
    EXPECT_EQ(p[0].volume, 0.0); // size from the radius
    EXPECT_EQ(p[2].volume, 4.5); // mm³, no radius needed
    EXPECT_EQ(p[0].epsilon, 1.6); // default
    EXPECT_EQ(p[1].x, 30.5);
    EXPECT_EQ(p[1].epsilon, 1.2);
    EXPECT_EQ(p[1].slices, 16);
    EXPECT_EQ(p[1].levels, 8);
    const std::string csv
        = write_temp("a.csv", "x,y,radius,epsilon\n# comment\n10 20 5\n1,2,3,1.1\n");
    ASSERT_TRUE(dfx::read_hanging_placements(csv, {}, p, &why)) << why;
    ASSERT_EQ(p.size(), 2u);
    EXPECT_EQ(p[1].epsilon, 1.1);
    ASSERT_TRUE(dfx::read_hanging_placements("10,20,5;30,40,6,1.9", {}, p, &why)) << why;
    ASSERT_EQ(p.size(), 2u);
    EXPECT_EQ(p[1].radius, 6);
}

TEST(HangingPlacements, MalformedInputNamesTheEntry)
{
    std::vector<dfx::HangingPlacement> p;
    std::string why;
    EXPECT_FALSE(
        dfx::read_hanging_placements(write_temp("b.json", "[{\"x\": 1, \"y\": 2}]"), {}, p, &why));
    EXPECT_NE(why.find("entry 0: missing \"radius\""), std::string::npos) << why;
    EXPECT_FALSE(dfx::read_hanging_placements(
        write_temp("e.json", "[{\"x\": 1, \"y\": 2, \"volume\": -1}]"), {}, p, &why));
    EXPECT_NE(why.find("entry 0: volume = -1 must be a positive"), std::string::npos) << why;
    EXPECT_FALSE(dfx::read_hanging_placements(write_temp("c.json", "{nope"), {}, p, &why));
    EXPECT_NE(why.find("not valid JSON"), std::string::npos) << why;
    EXPECT_FALSE(dfx::read_hanging_placements(write_temp("d.csv", "1,2,3\n4,5\n"), {}, p, &why));
    EXPECT_NE(why.find("line 2"), std::string::npos) << why;
    EXPECT_FALSE(dfx::read_hanging_placements("1,2,-3", {}, p, &why));
    EXPECT_NE(why.find("radius"), std::string::npos) << why;
    EXPECT_FALSE(dfx::read_hanging_placements("missing/file.json", {}, p, &why));
    EXPECT_NE(why.find("no such file"), std::string::npos) << why;
}

// attach=surface (the former default): placement on a plane facing the camera: the ring touches the
// plane at the pixel's surface point (attach=surface shifts the centre by r along the normal's
// horizontal part), r = radius_px · depth / f.
TEST(HangingPlacements, PlacedAtThePixelWithFootprintRadius)
{
    dfx::ProxySurface proxy;
    std::string why;
    ASSERT_TRUE(proxy.init(front_plane(), &why)) << why;
    dfx::HangingPlacement p;
    p.x = 120.5;
    p.y = 40.5;
    p.radius = 10;
    dfx::HangingResult result;
    dfx::HangingSettings former; // the former placement (no search, flat cap)
    former.attach = dfx::HangingAttach::Surface;
    ASSERT_TRUE(dfx::make_hanging_droplets(result, { p }, proxy, former)) << result.geterror();
    const dfx::MeshList& meshes = result.meshes;
    ASSERT_EQ(meshes.size(), 1u);
    const double s = k_depth / proxy.camera().focal_pixels;
    const Imath::V3d surface_point = k_depth / -proxy.camera().ray_direction(p.x, p.y).z
        * proxy.camera().ray_direction(p.x, p.y);
    const Imath::V3d centre = surface_point + Imath::V3d(0, 0, 10 * s);
    const Imath::V3d apex(meshes[0].positions.back());
    EXPECT_NEAR((apex - (centre - Imath::V3d(0, 10 * s, 0))).length(), 0.0, 1e-6);
    // The ring vertex nearest the plane touches it.
    double nearest = 1e9;
    for (int v : meshes[0].contact_vertices)
        nearest = std::min(nearest, double(meshes[0].positions[size_t(v)].z) + k_depth);
    EXPECT_NEAR(nearest, 0.0, 1e-6);
}

// attach=surface / centre keep the former behaviour: a placement outside the
// image or the proxy is skipped with a warning (attach=hang: an error,
// tests/hanging/pendant_test.cpp).
TEST(HangingBadInput, PlacementsOutsideTheImageOrProxyAreSkippedWithAWarning)
{
    static dfx::HangingDropletGenOp op;
    dfx::Params params(&op.decl());
    std::string why;
    ASSERT_TRUE(params.set("placements", "50,50,5;500,50,5;-1,10,5;150,50,5", &why));
    ASSERT_TRUE(params.set("attach", "surface", &why)) << why; // the former modes skip

    dfx::OpContext ctx;
    std::vector<dfx::Item> outputs;
    // Proxy only on the left half: (150, 50) is off the proxy.
    const auto proxy = front_plane([](int x, int) { return x < 100; });
    ASSERT_TRUE(op.run(ctx, { dfx::Item(), dfx::Item::data(proxy, "proxy.exr") }, params, outputs))
        << ctx.error;
    ASSERT_EQ(outputs[0].meshes->size(), 1u);
    ASSERT_EQ(ctx.warnings.size(), 3u);
    EXPECT_NE(ctx.warnings[0].find("outside the 200x150 image"), std::string::npos)
        << ctx.warnings[0];
    EXPECT_NE(ctx.warnings[1].find("outside the 200x150 image"), std::string::npos)
        << ctx.warnings[1];
    EXPECT_NE(ctx.warnings[2].find("outside the proxy"), std::string::npos) << ctx.warnings[2];
}

TEST(HangingBadInput, OperatorReportsEpsilonAndFileErrors)
{
    static dfx::HangingDropletGenOp op;
    for (const std::string& placements : { std::string("50,50,5,3"), std::string("nothere.csv") }) {
        dfx::Params params(&op.decl());
        ASSERT_TRUE(params.set("placements", placements, nullptr));
        dfx::OpContext ctx;
        std::vector<dfx::Item> outputs;
        EXPECT_FALSE(op.run(
            ctx, { dfx::Item(), dfx::Item::data(front_plane(), "proxy.exr") }, params, outputs));
        EXPECT_FALSE(ctx.error.empty());
    }
}
