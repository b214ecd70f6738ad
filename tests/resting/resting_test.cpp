// SPDX-License-Identifier: Apache-2.0
// --resting: height field + proxy -> closed droplet meshes on the proxy.
#include <gtest/gtest.h>

#include <cmath>

#include <OpenImageIO/imagebufalgo.h>

#include "droplet_fixtures.h"
#include "resting_droplets.h"

using OIIO::ImageBuf;
using namespace fixtures;

namespace {

constexpr int W = 320, H = 240;
constexpr double k_depth = 0.5; // metres

struct Built {
    dfx::MeshList meshes;
    dfx::RestingReport report;
    std::vector<std::string> warnings;
    bool ok = false;
    std::string error;
};

Built
build(const ImageBuf& heightfield, const ImageBuf& proxy_image, dfx::RestingSettings options = {},
    int nthreads = 0)
{
    Built b;
    dfx::ProxySurface proxy;
    if (!proxy.init(proxy_image, &b.error))
        return b;
    dfx::RestingResult r;
    b.ok = dfx::build_resting_meshes(r, proxy, heightfield, options, nthreads);
    b.meshes = std::move(r.meshes);
    b.report = r.report;
    b.warnings = r.warnings();
    b.error = r.geterror();
    return b;
}

ImageBuf
front_plane()
{
    return make_proxy(W, H, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1)));
}

double
focal_pixels()
{
    return dfx::make_camera(W, H, k_hfov, nullptr, 0, 0).focal_pixels;
}

const std::vector<Disc> k_discs
    = { { 80, 80, 30 }, { 200, 70, 18 }, { 250, 170, 40 }, { 90, 180, 12 } };

} // namespace

// Closed: every edge in exactly two faces, used once in each direction;
// outward: positive signed volume and vertex normals on the faces' side.
TEST(Resting, MeshesAreWatertightAndOutward)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, k_discs));
    for (int cell : { 0, 1, 3 }) {
        dfx::RestingSettings options;
        options.cell = cell;
        Built b = build(hf, front_plane(), options);
        ASSERT_TRUE(b.ok) << b.error;
        ASSERT_EQ(b.meshes.size(), k_discs.size());
        for (const auto& mesh : b.meshes) {
            std::string why;
            EXPECT_TRUE(dfx::is_watertight(mesh, &why)) << mesh.name << ": " << why;
            EXPECT_GT(dfx::signed_volume(mesh), 0.0) << mesh.name;
            EXPECT_TRUE(normals_agree_with_faces(mesh, &why)) << mesh.name << ": " << why;
            // No degenerate triangles: each at least 1e-4 of a pixel's footprint²
            // (crossings are kept 0.15 cell away from the nodes).
            const double s = k_depth / focal_pixels();
            EXPECT_GT(min_triangle_area(mesh), 1e-4 * s * s) << mesh.name;
            EXPECT_FALSE(mesh.crease_edges.empty());
            EXPECT_FALSE(mesh.contact_vertices.empty());
        }
    }
}

// Oracle: ∫h dA = Σ_pixels h·s·(z0/f)² on a plane facing the camera at depth z0
// (each pixel covers exactly (z0/f)² m² there, heights are pixels × s = z0/f),
// computed here from the height-field image, independent of the mesher.
// At full resolution (cell=1) and without the volume rescale the mesh must hold
// it within 1 % (the figure) for droplets of radius ≥ 30 px (the linear
// ramp from the edge pixel to the contact line 0.5 px further out loses about
// 0.25·h_edge per unit of perimeter: −1.4 % at R = 18, −0.6 % at R = 30); the
// default (auto cell + per-droplet rescale) within 1 % for every size.
TEST(Resting, VolumeEqualsTheHeightFieldIntegral)
{
    // Listed in raster order of their first pixel, i.e. label order.
    const std::vector<Disc> discs
        = { { 250, 50, 40 }, { 80, 100, 30 }, { 200, 140, 18 }, { 60, 210, 10 } };
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, discs));
    const double s = k_depth / focal_pixels();
    for (bool raw : { true, false }) {
        dfx::RestingSettings options;
        if (raw) {
            options.cell = 1;
            options.preserve_volume = false;
        }
        Built b = build(hf, front_plane(), options);
        ASSERT_TRUE(b.ok) << b.error;
        ASSERT_EQ(b.meshes.size(), discs.size());
        for (size_t k = 0; k < b.meshes.size(); ++k) {
            if (raw && k >= 2)
                continue; // small droplets: raw meshing is outside 1 % (see above)
            const double oracle = height_sum(hf, int(k) + 1) * s * s * s;
            const double volume = dfx::signed_volume(b.meshes[k]);
            EXPECT_NEAR(volume / oracle, 1.0, 0.01) << "droplet " << k << (raw ? " (raw)" : "");
        }
    }
}

// The base and the contact line lie on the proxy; the top is at h·s along the
// normal. Tilted plane: exact (tangent planes of a plane are the plane), 1e-6 of
// the depth for float storage. Cylinder: the blend of neighbouring tangent
// planes deviates by O(δ²κ/cos³θ) (δ ≤ 1 px footprint s, θ the view angle to
// the normal); tolerance 0.01·s, a hundredth of a pixel.
TEST(Resting, BaseAndContactLineLieOnTheProxy)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, k_discs));
    const Imath::V3d tilt_n = Imath::V3d(0.3, 0.5, 1).normalized();
    const Imath::V3d tilt_p(0, 0, -k_depth);
    {
        Built b = build(hf, make_proxy(W, H, plane(tilt_p, tilt_n)));
        ASSERT_TRUE(b.ok) << b.error;
        ASSERT_EQ(b.meshes.size(), k_discs.size());
        for (const auto& mesh : b.meshes)
            for (int v : mesh.contact_vertices)
                EXPECT_NEAR(
                    (Imath::V3d(mesh.positions[v]) - tilt_p).dot(tilt_n), 0.0, 1e-6 * k_depth);
    }
    {
        const Imath::V3d axis_centre(0, 0, -k_depth - 0.4);
        const double radius = 0.4;
        Built b = build(hf, make_proxy(W, H, vertical_cylinder(axis_centre, radius)));
        ASSERT_TRUE(b.ok) << b.error;
        ASSERT_EQ(b.meshes.size(), k_discs.size());
        double worst = 0;
        for (const auto& mesh : b.meshes)
            for (int v : mesh.contact_vertices) {
                const Imath::V3d p(mesh.positions[v]);
                worst = std::max(
                    worst, std::abs(std::hypot(p.x - axis_centre.x, p.z - axis_centre.z) - radius));
            }
        EXPECT_LT(worst, 0.01 * k_depth / focal_pixels());
    }
}

// How round a closed contour is, seen from `centre` (pixels): the radius range
// and the RMS deviation from the mean radius.
struct Roundness {
    double lo = 1e9, hi = 0, mean = 0, rms = 0;
    int count = 0;
};

Roundness
roundness(const std::vector<Imath::V2d>& points, const Imath::V2d& centre)
{
    Roundness r;
    for (const auto& p : points) {
        const double d = (p - centre).length();
        r.lo = std::min(r.lo, d), r.hi = std::max(r.hi, d), r.mean += d;
    }
    r.count = int(points.size());
    r.mean /= std::max(1, r.count);
    for (const auto& p : points)
        r.rms += ((p - centre).length() - r.mean) * ((p - centre).length() - r.mean);
    r.rms = std::sqrt(r.rms / std::max(1, r.count));
    return r;
}

// The contour a mesher without sub-pixel placement would give: the digitised
// disc's boundary, i.e. the midpoints between each inside pixel centre and its
// outside 4-neighbours (a staircase of pixel edges).
std::vector<Imath::V2d>
staircase_contour(const Disc& disc)
{
    auto inside = [&](int x, int y) {
        return std::hypot(x + 0.5 - disc.cx, y + 0.5 - disc.cy) <= disc.radius;
    };
    std::vector<Imath::V2d> points;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            if (!inside(x, y))
                continue;
            const int dx[4] = { 1, -1, 0, 0 }, dy[4] = { 0, 0, 1, -1 };
            for (int k = 0; k < 4; ++k)
                if (!inside(x + dx[k], y + dy[k]))
                    points.emplace_back(x + 0.5 + 0.5 * dx[k], y + 0.5 + 0.5 * dy[k]);
        }
    return points;
}

// Sub-pixel contact line: for a disc stroke of radius R the contour vertices,
// projected back to the image, lie closer to the circle than the staircase of
// the digitised disc does. Oracle: within 0.5 px of R (the 0.5-level of the
// blurred mask of a digitised disc lies between R − ½ and R + 1/√2), a radius
// spread under 0.8 px and an RMS deviation from the mean radius under 0.2 px.
// The staircase itself (negative control, staircase_contour) measures 0.96 px
// and 0.24 px here and must fail both bounds; the mesher measures 0.72 px and
// 0.17 px (docs/design.md §8.2: a smoothed staircase, not yet a true circle — a
// wider blur barely helps: 0.53 px / 0.10 px at contour_sigma = 2).
TEST(Resting, ContactLineIsSubPixelAndRound)
{
    const Disc disc { 160.3, 120.7, 35 };
    const Imath::V2d centre(disc.cx, disc.cy);
    const double max_spread = 0.8, max_rms = 0.2;
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, { disc }));
    dfx::RestingSettings options;
    options.cell = 1;
    Built b = build(hf, front_plane(), options);
    ASSERT_TRUE(b.ok) << b.error;
    ASSERT_EQ(b.meshes.size(), 1u);
    const dfx::Camera cam = dfx::make_camera(W, H, k_hfov, nullptr, 0, 0);
    const auto& mesh = b.meshes[0];
    std::vector<uint8_t> on_crease(mesh.positions.size(), 0);
    for (const auto& e : mesh.crease_edges)
        on_crease[size_t(e[0])] = on_crease[size_t(e[1])] = 1;
    std::vector<Imath::V2d> contour;
    for (size_t v = 0; v < mesh.positions.size(); ++v) {
        if (!on_crease[v])
            continue;
        double px, py;
        ASSERT_TRUE(cam.project(Imath::V3d(mesh.positions[v]), px, py));
        contour.emplace_back(px, py);
    }
    const Roundness mesh_round = roundness(contour, centre);
    std::printf("contact line: %d vertices, radius %.3f..%.3f (mean %.3f), rms %.4f px\n",
        mesh_round.count, mesh_round.lo, mesh_round.hi, mesh_round.mean, mesh_round.rms);
    EXPECT_GT(mesh_round.count, 150);
    EXPECT_GT(mesh_round.lo, disc.radius - 0.5);
    EXPECT_LT(mesh_round.hi, disc.radius + 1.0);
    EXPECT_LT(mesh_round.hi - mesh_round.lo, max_spread);
    EXPECT_LT(mesh_round.rms, max_rms);

    // The oracle rejects a staircase.
    const Roundness stairs = roundness(staircase_contour(disc), centre);
    std::printf("staircase:    %d points, radius %.3f..%.3f (mean %.3f), rms %.4f px\n",
        stairs.count, stairs.lo, stairs.hi, stairs.mean, stairs.rms);
    EXPECT_GT(stairs.hi - stairs.lo, max_spread) << "the spread bound must reject a staircase";
    EXPECT_GT(stairs.rms, max_rms) << "the RMS bound must reject a staircase";
}

// Heights run along the normal and are scaled by the pixel footprint: without
// the rescale, the highest top vertex is max(h)·s above the plane (float: 1e-5).
TEST(Resting, HeightIsAlongTheNormalInFootprintUnits)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, { { 160.5, 120.5, 30 } }));
    std::vector<float> v(size_t(W) * H * 2);
    hf.get_pixels(hf.roi(), OIIO::TypeFloat, v.data());
    float peak = 0;
    for (size_t i = 0; i < size_t(W) * H; ++i)
        peak = std::max(peak, v[2 * i]);
    dfx::RestingSettings options;
    options.cell = 1;
    options.preserve_volume = false;
    Built b = build(hf, front_plane(), options);
    ASSERT_TRUE(b.ok) << b.error;
    double top = -1e9;
    for (const auto& p : b.meshes[0].positions)
        top = std::max(top, double(p.z));
    const double s = k_depth / focal_pixels();
    EXPECT_NEAR(top - (-k_depth), peak * s, 1e-5 * peak * s);
}

TEST(Resting, SameMeshesForAnyThreadCount)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, k_discs));
    Built a = build(hf, front_plane(), {}, 1), b = build(hf, front_plane(), {}, 2);
    ASSERT_EQ(a.meshes.size(), b.meshes.size());
    for (size_t k = 0; k < a.meshes.size(); ++k) {
        EXPECT_EQ(a.meshes[k].positions, b.meshes[k].positions);
        EXPECT_EQ(a.meshes[k].triangles, b.meshes[k].triangles);
    }
}

// ---------------------------------------------------------------------------
// The operator and bad input
// ---------------------------------------------------------------------------

namespace {

struct OpRun {
    bool ok = false;
    dfx::OpContext ctx;
    std::vector<dfx::Item> outputs;
};

OpRun
run_op(const dfx::Item& meshes, const ImageBuf& proxy, const ImageBuf& hf,
    const std::vector<std::pair<std::string, std::string>>& mods = {})
{
    static dfx::RestingDropletsOp op;
    dfx::Params params(&op.decl());
    for (const auto& [k, v] : mods) {
        std::string why;
        EXPECT_TRUE(params.set(k, v, &why)) << why;
    }
    OpRun r;
    r.ok = op.run(r.ctx,
        { meshes, dfx::Item::data(proxy, "proxy.exr"), dfx::Item::data(hf, "hf.exr") }, params,
        r.outputs);
    return r;
}

bool
any_contains(const std::vector<std::string>& messages, const std::string& needle)
{
    for (const auto& m : messages)
        if (m.find(needle) != std::string::npos)
            return true;
    return false;
}

} // namespace

TEST(RestingOp, AppendsToAnInputMeshList)
{
    dfx::TriangleMesh marker;
    marker.name = "existing";
    const dfx::Item input = dfx::Item::mesh({ marker }, "earlier");
    OpRun r = run_op(input, front_plane(), heightfield_of(disc_strokes(W, H, k_discs)));
    ASSERT_TRUE(r.ok) << r.ctx.error;
    ASSERT_TRUE(r.outputs[0].is_mesh());
    ASSERT_EQ(r.outputs[0].meshes->size(), k_discs.size() + 1);
    EXPECT_EQ((*r.outputs[0].meshes)[0].name, "existing");
}

TEST(RestingOp, NoStrokesGivesNoDropletsAndPassesInputThrough)
{
    ImageBuf empty_strokes(OIIO::ImageSpec(W, H, 1, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(empty_strokes);
    const ImageBuf hf = heightfield_of(empty_strokes);
    OpRun none = run_op(dfx::Item(), front_plane(), hf);
    ASSERT_TRUE(none.ok) << none.ctx.error;
    EXPECT_TRUE(none.ctx.warnings.empty());
    EXPECT_TRUE(none.outputs[0].meshes->empty());
    const dfx::Item input = dfx::Item::mesh({ dfx::TriangleMesh() }, "earlier");
    OpRun identity = run_op(input, front_plane(), hf);
    ASSERT_TRUE(identity.ok);
    EXPECT_EQ(identity.outputs[0].meshes.get(), input.meshes.get()); // the same list, untouched
}

TEST(RestingBadInput, DropletOutsideTheProxyIsSkippedWithAWarning)
{
    // Proxy coverage only on the left half: the droplet at x = 250 is off it.
    const ImageBuf proxy = make_proxy(W, H, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1)),
        [](int x, int) { return x < 160; });
    OpRun r = run_op(dfx::Item(), proxy, heightfield_of(disc_strokes(W, H, k_discs)));
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(any_contains(r.ctx.warnings, "outside the proxy")) << r.ctx.warnings.size();
    EXPECT_EQ(r.outputs[0].meshes->size(), 2u); // the two discs left of x = 160 (radius ≤ 30)
}

TEST(RestingBadInput, HugeDropletStaysUnderTheVertexBound)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, { { 160, 120, 110 } }));
    OpRun r
        = run_op(dfx::Item(), front_plane(), hf, { { "cell", "1" }, { "max_vertices", "2000" } });
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(any_contains(r.ctx.warnings, "max_vertices"));
    ASSERT_EQ(r.outputs[0].meshes->size(), 1u);
    const auto& mesh = (*r.outputs[0].meshes)[0];
    EXPECT_LE(mesh.positions.size(), 2000u + 2 * 400u); // + contour (≤ 2·perimeter/cell)
    EXPECT_TRUE(dfx::is_watertight(mesh));
}

TEST(RestingBadInput, ClearErrors)
{
    const ImageBuf hf = heightfield_of(disc_strokes(W, H, k_discs));
    // Size mismatch.
    OpRun size = run_op(dfx::Item(),
        make_proxy(W / 2, H / 2, plane(Imath::V3d(0, 0, -k_depth), Imath::V3d(0, 0, 1))), hf);
    EXPECT_FALSE(size.ok);
    EXPECT_NE(size.ctx.error.find("160x120"), std::string::npos) << size.ctx.error;
    // Not a proxy (no N/P/A channels).
    OpRun notproxy = run_op(dfx::Item(), hf, hf);
    EXPECT_FALSE(notproxy.ok);
    EXPECT_NE(notproxy.ctx.error.find("N.X"), std::string::npos) << notproxy.ctx.error;
    // Not a height field.
    OpRun nothf = run_op(dfx::Item(), front_plane(), front_plane());
    EXPECT_FALSE(nothf.ok);
    EXPECT_NE(nothf.ctx.error.find("'height'"), std::string::npos) << nothf.ctx.error;
    // No camera metadata.
    ImageBuf bare = front_plane();
    bare.specmod().erase_attribute("dfx:hfov");
    OpRun nocam = run_op(dfx::Item(), bare, hf);
    EXPECT_FALSE(nocam.ok);
    EXPECT_NE(nocam.ctx.error.find("dfx:hfov"), std::string::npos) << nocam.ctx.error;
}
