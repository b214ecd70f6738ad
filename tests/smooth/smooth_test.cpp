// SPDX-License-Identifier: Apache-2.0
// --smooth: OpenSubdiv refinement keeps droplets closed, outward, on the proxy.
#include <gtest/gtest.h>

#include <cmath>

#include <dfx/proxy_surface.h>

#include "../resting/droplet_fixtures.h"
#include "hanging_mesh.h"
#include "resting_mesh.h"
#include "smooth_meshes.h"

using namespace fixtures;

namespace {

constexpr int W = 320, H = 240;
constexpr double k_depth = 0.5;

dfx::MeshList
resting_meshes(const OIIO::ImageBuf& proxy_image, const std::vector<Disc>& discs)
{
    dfx::ProxySurface proxy;
    std::string why;
    EXPECT_TRUE(proxy.init(proxy_image, &why)) << why;
    dfx::RestingResult r;
    EXPECT_TRUE(dfx::build_resting_meshes(r, proxy, heightfield_of(disc_strokes(W, H, discs))))
        << r.geterror();
    return r.meshes;
}

const std::vector<Disc> k_discs
    = { { 80, 80, 30 }, { 200, 70, 20 }, { 250, 170, 50 }, { 90, 180, 12 } };

} // namespace

// Level 2 Loop on resting droplets (a plane facing the camera) and hanging
// droplets: closed and consistently oriented (is_watertight), positive volume,
// limit normals on the faces' side; the contact line (creased) and the base
// stay on the plane (float storage: 1e-6 of the depth); |ΔV/V| < 3 %.
TEST(Smooth, RestingDropletsStayClosedOutwardAndOnTheProxy)
{
    const Imath::V3d n = Imath::V3d(0.2, 0.4, 1).normalized(), p0(0, 0, -k_depth);
    const dfx::MeshList in = resting_meshes(make_proxy(W, H, plane(p0, n)), k_discs);
    ASSERT_EQ(in.size(), k_discs.size());
    for (int level : { 1, 2 }) {
        dfx::SmoothSettings settings;
        settings.level = level;
        dfx::SmoothResult result;
        ASSERT_TRUE(dfx::smooth_meshes(result, in, settings)) << result.geterror();
        const dfx::MeshList& out = result.meshes;
        std::string why;
        ASSERT_EQ(out.size(), in.size());
        for (size_t k = 0; k < out.size(); ++k) {
            const auto& mesh = out[k];
            EXPECT_EQ(mesh.triangles.size(), in[k].triangles.size() << (2 * level));
            EXPECT_TRUE(dfx::is_watertight(mesh, &why)) << mesh.name << ": " << why;
            EXPECT_TRUE(normals_agree_with_faces(mesh, &why)) << mesh.name << ": " << why;
            const double before = dfx::signed_volume(in[k]), after = dfx::signed_volume(mesh);
            EXPECT_GT(after, 0.0);
            EXPECT_LT(std::abs(after / before - 1.0), 0.03) << mesh.name << " level " << level;
            ASSERT_FALSE(mesh.contact_vertices.empty());
            for (int v : mesh.contact_vertices)
                ASSERT_NEAR(
                    (Imath::V3d(mesh.positions[size_t(v)]) - p0).dot(n), 0.0, 1e-6 * k_depth)
                    << mesh.name;
            EXPECT_FALSE(mesh.crease_edges.empty());
        }
        EXPECT_LT(result.report.worst_relative_change, 0.03);
    }
}

TEST(Smooth, HangingDropletsStayClosedWithTheRingInPlace)
{
    const Imath::V3d attach(0.01, 0.02, -0.5);
    dfx::TriangleMesh mesh;
    ASSERT_TRUE(dfx::build_hanging_mesh(attach, 0.004, 1.6, 32, 16, mesh, nullptr));
    for (auto scheme : { dfx::SubdivisionScheme::Loop, dfx::SubdivisionScheme::CatmullClark }) {
        dfx::TriangleMesh out;
        std::string why;
        ASSERT_TRUE(dfx::subdivide_mesh(mesh, 2, scheme, out, &why)) << why;
        EXPECT_TRUE(dfx::is_watertight(out, &why)) << why;
        EXPECT_TRUE(normals_agree_with_faces(out, &why)) << why;
        const double change = dfx::signed_volume(out) / dfx::signed_volume(mesh) - 1.0;
        EXPECT_LT(std::abs(change), 0.03);
        // The creased ring and the flat cap stay in the attachment plane y = attach.y.
        ASSERT_FALSE(out.contact_vertices.empty());
        for (int v : out.contact_vertices)
            EXPECT_NEAR(out.positions[size_t(v)].y, attach.y, 1e-6);
    }
}

// Identity: level 0 pushes the same list back (no copy).
TEST(SmoothOp, LevelZeroIsIdentity)
{
    static dfx::SmoothMeshesOp op;
    dfx::Params params(&op.decl());
    ASSERT_TRUE(params.set("level", "0", nullptr));
    const dfx::Item input = dfx::Item::mesh(
        resting_meshes(
            make_proxy(W, H, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1))), k_discs),
        "rest");
    dfx::OpContext ctx;
    std::vector<dfx::Item> outputs;
    ASSERT_TRUE(op.run(ctx, { input }, params, outputs));
    EXPECT_EQ(outputs[0].meshes.get(), input.meshes.get());
}

TEST(SmoothOp, ReportsTheVolumeChange)
{
    static dfx::SmoothMeshesOp op;
    dfx::Params params(&op.decl());
    const dfx::Item input = dfx::Item::mesh(
        resting_meshes(
            make_proxy(W, H, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1))), k_discs),
        "rest");
    dfx::OpContext ctx;
    std::vector<dfx::Item> outputs;
    ASSERT_TRUE(op.run(ctx, { input }, params, outputs)) << ctx.error;
    ASSERT_EQ(ctx.infos.size(), 1u);
    EXPECT_NE(ctx.infos[0].find("volume change"), std::string::npos) << ctx.infos[0];
}

TEST(SmoothBadInput, TooManyTrianglesIsAClearError)
{
    dfx::TriangleMesh mesh;
    ASSERT_TRUE(dfx::build_hanging_mesh(Imath::V3d(0), 1, 1.6, 32, 16, mesh, nullptr));
    dfx::SmoothSettings settings;
    settings.level = 5;
    settings.max_triangles = 100000;
    dfx::SmoothResult result;
    EXPECT_FALSE(dfx::smooth_meshes(result, { mesh }, settings));
    const std::string why = result.geterror();
    EXPECT_NE(why.find("above the limit"), std::string::npos) << why;
}

TEST(SmoothBadInput, NonManifoldMeshIsAnErrorNotACrash)
{
    // Three triangles sharing the edge (0, 1): not a 2-manifold. Oracle: the
    // definition (an edge in more than two faces). The smoothing refuses it with
    // a message naming the edge and the mesh, and produces nothing.
    dfx::TriangleMesh mesh;
    mesh.name = "fin";
    mesh.positions = { { 0, 0, 0 }, { 1, 0, 0 }, { 0, 1, 0 }, { 0, -1, 0 }, { 0, 0, 1 } };
    mesh.triangles = { { 0, 1, 2 }, { 1, 0, 3 }, { 0, 1, 4 } };
    std::string why;
    EXPECT_FALSE(dfx::check_manifold(mesh, &why));
    EXPECT_NE(why.find("edge (0, 1) is shared by 3 triangles"), std::string::npos) << why;
    dfx::TriangleMesh out;
    why.clear();
    EXPECT_FALSE(dfx::subdivide_mesh(mesh, 1, dfx::SubdivisionScheme::Loop, out, &why));
    EXPECT_NE(why.find("not a 2-manifold"), std::string::npos) << why;
    EXPECT_NE(why.find("edge (0, 1)"), std::string::npos) << why;
    // Through the operator's C++ form: the error names the mesh.
    dfx::SmoothResult result;
    EXPECT_FALSE(dfx::smooth_meshes(result, { mesh }));
    const std::string error = result.geterror();
    EXPECT_NE(error.find("mesh 0 ('fin')"), std::string::npos) << error;
    EXPECT_NE(error.find("not a 2-manifold"), std::string::npos) << error;
    EXPECT_TRUE(result.meshes.empty() || result.meshes[0].positions.empty());
    // A closed manifold mesh passes the check.
    dfx::TriangleMesh drop;
    ASSERT_TRUE(dfx::build_hanging_mesh(Imath::V3d(0), 1, 1.6, 16, 8, drop, nullptr));
    EXPECT_TRUE(dfx::check_manifold(drop, &why)) << why;
}
