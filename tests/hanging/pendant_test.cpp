// SPDX-License-Identifier: Apache-2.0
// --hanging attach=hang: the Young–Laplace pendant profile against its
// closed-form small-drop limit (a spherical cap) and the ODE's own identities,
// and the attached mesh against the PROXY image it hangs from
// (plugins/heightfield/README.md, HangingDropletGen).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <dfx/constants.h>

#include "proxy_fixtures.h"
#include "hanging_droplets.h"

using namespace fixtures;

namespace {

constexpr int W = 200, H = 150;
constexpr double k_ell = dfx::k_water_capillary_length;

double
deg(double d)
{
    return d * dfx::k_pi / 180.0;
}

// The PROXY image's covered pixels as tangent planes (P, N): the brute-force
// oracle the attached meshes are checked against.
struct ProxySamples {
    std::vector<Imath::V3d> p, n;
    explicit ProxySamples(const OIIO::ImageBuf& proxy)
    {
        std::vector<float> v(size_t(W) * H * 7);
        proxy.get_pixels(proxy.roi(), OIIO::TypeFloat, v.data());
        for (size_t i = 0; i < size_t(W) * H; ++i) {
            const float* px = &v[i * 7];
            if (px[6] < 0.5f)
                continue;
            n.emplace_back(px[0], px[1], px[2]);
            p.emplace_back(px[3], px[4], px[5]);
        }
    }
    size_t nearest(const Imath::V3d& q) const
    {
        size_t best = 0;
        double best_d = 1e30;
        for (size_t i = 0; i < p.size(); ++i) {
            const double d = (q - p[i]).length2();
            if (d < best_d)
                best_d = d, best = i;
        }
        return best;
    }
    // Distance from q to the tangent plane of the nearest sample, and the
    // distance to that sample itself.
    double distance(const Imath::V3d& q, double* to_sample = nullptr) const
    {
        const size_t i = nearest(q);
        if (to_sample)
            *to_sample = (q - p[i]).length();
        return std::abs((q - p[i]).dot(n[i]));
    }
    // Signed: > 0 on the side the normal points to (the air).
    double side(const Imath::V3d& q) const
    {
        const size_t i = nearest(q);
        return (q - p[i]).dot(n[i]);
    }
};

struct Hung {
    dfx::HangingResult result;
    bool ok = false;
};

Hung
hang(const OIIO::ImageBuf& image, double x, double y, double radius_px,
    dfx::HangingSettings settings = {})
{
    Hung h;
    dfx::ProxySurface proxy;
    std::string why;
    EXPECT_TRUE(proxy.init(image, &why)) << why;
    dfx::HangingPlacement p = dfx::default_placement(settings);
    p.x = x, p.y = y, p.radius = radius_px, p.slices = 48, p.levels = 32;
    h.ok = dfx::make_hanging_droplets(h.result, { p }, proxy, settings);
    return h;
}

// An underside facing down and towards the camera at `tilt` from straight
// down, through (0, y0, -0.3): seen in the upper half of the image.
OIIO::ImageBuf
underside(double tilt_degrees, double y0 = 0.02)
{
    const double t = deg(tilt_degrees);
    return make_proxy(
        W, H, plane(Imath::V3d(0, y0, -0.3), Imath::V3d(0, -std::cos(t), std::sin(t))));
}

// A horizontal cylinder (axis along world X) of radius R through (0, y0,
// z0): a stem; its lower silhouette faces down.
OIIO::ImageBuf
stem(double y0, double z0, double R)
{
    return make_proxy(W, H, cylinder(Imath::V3d(0, y0, z0), Imath::V3d(1, 0, 0), R));
}

// The attachment checks on one mesh (stated in the test comments below).
// tol: allowed distance to the nearest pixel's tangent plane, plus, on a
// proxy of curvature radius `curvature_radius`, that plane's own departure
// from the surface at the vertex, d²/(2R) (d = distance to the pixel's point).
void
expect_attached(const dfx::TriangleMesh& mesh, const ProxySamples& solid, double tol,
    double near_sample, double curvature_radius = 1e30)
{
    std::string why;
    EXPECT_TRUE(dfx::is_watertight(mesh, &why)) << why;
    EXPECT_GT(dfx::signed_volume(mesh), 0.0);
    EXPECT_TRUE(normals_agree_with_faces(mesh, &why)) << why;
    ASSERT_FALSE(mesh.contact_vertices.empty());
    double worst = 0, worst_far = 0;
    for (int v : mesh.contact_vertices) {
        double to_sample = 0;
        const double d = solid.distance(Imath::V3d(mesh.positions[size_t(v)]), &to_sample);
        worst = std::max(worst, d - to_sample * to_sample / (2 * curvature_radius));
        worst_far = std::max(worst_far, to_sample);
    }
    EXPECT_LT(worst, tol) << "a contact vertex is off the proxy surface";
    EXPECT_LT(worst_far, near_sample) << "a contact vertex is far from every proxy sample";
    // Every other vertex is on the air side of the solid (the drop hangs
    // below it, it does not poke through).
    std::vector<uint8_t> contact(mesh.positions.size(), 0);
    for (int v : mesh.contact_vertices)
        contact[size_t(v)] = 1;
    for (size_t v = 0; v < mesh.positions.size(); ++v)
        if (!contact[v]) {
            EXPECT_GT(solid.side(Imath::V3d(mesh.positions[v])), -tol) << "vertex " << v;
        }
}

// No flat cap: the fraction of the mesh's area in facets that are horizontal
// and face up (outward normal within 5° of +Y) with a vertex off the proxy by
// more than tol — a flat cap exposed to air. A curved free surface has little
// area that flat (a sphere: (1 − cos 5°)/2 = 0.2 %); the former bell's flat
// cap is a quarter of its area.
double
exposed_flat_fraction(const dfx::TriangleMesh& mesh, const ProxySamples& solid, double tol)
{
    double flat = 0, total = 0;
    for (const Imath::V3i& t : mesh.triangles) {
        const Imath::V3d a(mesh.positions[size_t(t[0])]), b(mesh.positions[size_t(t[1])]),
            c(mesh.positions[size_t(t[2])]);
        const Imath::V3d cross = (b - a).cross(c - a);
        const double area = 0.5 * cross.length();
        total += area;
        if (cross.normalized().y < std::cos(deg(5)))
            continue;
        if (solid.distance(a) > tol || solid.distance(b) > tol || solid.distance(c) > tol)
            flat += area;
    }
    return flat / total;
}

} // namespace

// Small-drop limit, closed form: with no gravity (ℓ → ∞) the profile is the
// sphere of radius b, x = b sin φ, z = b(1 − cos φ), and the liquid below the
// contact at φ = θ is the spherical cap V = π h² (3b − h)/3, h = b(1 − cos θ).
TEST(PendantProfile, WithoutGravityItIsASphericalCap)
{
    const double b = 1e-3;
    for (double theta : { 60.0, 90.0, 110.0, 150.0 }) {
        std::vector<dfx::PendantPoint> p;
        ASSERT_TRUE(dfx::pendant_profile(b, 1e6, deg(theta), p));
        for (const dfx::PendantPoint& q : p) {
            EXPECT_NEAR(q.x, b * std::sin(q.phi), 1e-9 * b);
            EXPECT_NEAR(q.z, b * (1 - std::cos(q.phi)), 1e-9 * b);
        }
        EXPECT_NEAR(p.back().phi, deg(theta), 1e-9);
        const double h = b * (1 - std::cos(deg(theta)));
        const double cap = dfx::k_pi * h * h * (3 * b - h) / 3;
        EXPECT_NEAR(p.back().volume, cap, 1e-8 * cap) << theta;
    }
}

// With water's ℓ = 2.7 mm the profile tends to that cap as the Bond number
// (b/ℓ)² → 0, and its departure (drop length minus the cap height, relative)
// is first order in the Bond number: halving b quarters it (ratio in [3.5, 4.5]).
TEST(PendantProfile, SmallDropLimitIsFirstOrderInBond)
{
    const double theta = deg(110);
    auto departure = [&](double b) {
        std::vector<dfx::PendantPoint> p;
        EXPECT_TRUE(dfx::pendant_profile(b, k_ell, theta, p));
        const double h = b * (1 - std::cos(theta));
        return (p.back().z - h) / h;
    };
    const double d1 = departure(0.2e-3), d2 = departure(0.1e-3);
    EXPECT_GT(d1, 0.0); // gravity lengthens the drop
    EXPECT_LT(d1, 0.05);
    EXPECT_GT(d1 / d2, 3.5);
    EXPECT_LT(d1 / d2, 4.5);
}

// The ODE check, on the profile's points alone: (1) the Young–Laplace
// equation with the curvatures measured from the (x, z) polyline (κ1 of the
// circle through three neighbours, κ2 = sin φ / x with sin φ = Δz/Δs),
// κ1 + κ2 = 2/b − z/ℓ²; (2) the vertical force balance on the liquid below
// height z, 2π x sin φ = V/ℓ² + π x² (2/b − z/ℓ²) (surface tension at the
// cut = weight + pressure on the cut, all / γ). A large drop (b = 1.4 mm).
TEST(PendantProfile, SatisfiesYoungLaplaceAndForceBalance)
{
    const double b = 1.4e-3; // near the detach limit at 110° (b ≈ 1.5 mm)
    std::vector<dfx::PendantPoint> p;
    ASSERT_TRUE(dfx::pendant_profile(b, k_ell, deg(110), p));
    ASSERT_GT(p.size(), 200u);
    double worst_yl = 0, worst_force = 0;
    for (size_t k = 20; k + 21 < p.size(); k += 7) {
        const Imath::V2d a(p[k - 1].x, p[k - 1].z), m(p[k].x, p[k].z), c(p[k + 1].x, p[k + 1].z);
        const double area2 = (m - a).cross(c - a); // twice the signed area
        const double k1 = 2 * area2 / ((m - a).length() * (c - m).length() * (c - a).length());
        const double sin_phi = (c.y - a.y) / (c - a).length();
        const double lhs = k1 + sin_phi / m.x;
        const double rhs = 2 / b - m.y / (k_ell * k_ell);
        worst_yl = std::max(worst_yl, std::abs(lhs - rhs) * b);
        const double force = 2 * dfx::k_pi * p[k].x * std::sin(p[k].phi);
        const double balance = p[k].volume / (k_ell * k_ell)
            + dfx::k_pi * p[k].x * p[k].x * (2 / b - p[k].z / (k_ell * k_ell));
        worst_force = std::max(worst_force, std::abs(force - balance) / (2 * dfx::k_pi * b));
    }
    EXPECT_LT(worst_yl, 1e-4);
    EXPECT_LT(worst_force, 1e-9);
}

// pendant_for_volume: the volume asked for, the drop elongates with size
// (length / widest diameter grows with V), and past the largest static
// volume it refuses with the Bond number.
TEST(PendantProfile, VolumeElongationAndDetachLimit)
{
    const double theta = deg(110);
    double previous = 0;
    for (double r : { 0.3e-3, 0.8e-3, 1.3e-3, 1.8e-3 }) {
        const double v = 4.0 / 3.0 * dfx::k_pi * r * r * r;
        std::vector<dfx::PendantPoint> p;
        std::string why;
        ASSERT_TRUE(dfx::pendant_for_volume(v, k_ell, theta, p, nullptr, &why)) << why;
        EXPECT_NEAR(p.back().volume, v, 1e-6 * v);
        double widest = 0;
        for (const auto& q : p)
            widest = std::max(widest, q.x);
        const double aspect = p.back().z / (2 * widest);
        EXPECT_GT(aspect, previous * 1.01) << r;
        previous = aspect;
    }
    const double v_max = dfx::pendant_max_volume(k_ell, theta);
    EXPECT_GT(v_max, 10e-9); // tens of mm³: a drop of a few mm hangs
    EXPECT_LT(v_max, 100e-9);
    std::vector<dfx::PendantPoint> p;
    std::string why;
    EXPECT_TRUE(dfx::pendant_for_volume(0.99 * v_max, k_ell, theta, p, nullptr, &why)) << why;
    EXPECT_FALSE(dfx::pendant_for_volume(1.01 * v_max, k_ell, theta, p, nullptr, &why));
    EXPECT_NE(why.find("too large to hang"), std::string::npos) << why;
    EXPECT_NE(why.find("Bond number"), std::string::npos) << why;
}

// Under a horizontal ceiling the drop is the profile of revolution: closed,
// outward, its top the wetted patch on the proxy (brute force over the PROXY
// image's pixels: contact vertices within 1e-6 m of the nearest pixel's
// tangent plane, and within 2 pixel spacings of that pixel), the apex
// straight below the attachment, the volume that of the placement (2 %: the
// 48 × 32 polygon).
TEST(HangingAttached, UnderACeiling)
{
    const OIIO::ImageBuf image = underside(0.0);
    const ProxySamples solid(image);
    const Hung h = hang(image, 100.5, 20.5, 3.0);
    ASSERT_TRUE(h.ok) << h.result.geterror();
    ASSERT_EQ(h.result.meshes.size(), 1u);
    const dfx::TriangleMesh& mesh = h.result.meshes[0];
    expect_attached(mesh, solid, 1e-6, 2e-3);
    EXPECT_LT(exposed_flat_fraction(mesh, solid, 1e-6), 0.01);
    const Imath::V3d apex(mesh.positions[size_t(48 * 32)]);
    const Imath::V3d centre(mesh.positions.back());
    EXPECT_NEAR(apex.x, centre.x, 1e-7);
    EXPECT_NEAR(apex.z, centre.z, 1e-7);
    EXPECT_LT(apex.y, centre.y);
    // The placement's volume: the sphere of 3 px at the attachment's depth.
    dfx::ProxySurface proxy;
    ASSERT_TRUE(proxy.init(image, nullptr));
    const double r = 3.0 * proxy.camera().pixel_footprint(-centre.z);
    const double v = 4.0 / 3.0 * dfx::k_pi * r * r * r;
    EXPECT_NEAR(dfx::signed_volume(mesh), v, 0.02 * v);
}

// Tilted undersides (20° and 55° from facing straight down): the axis stays
// along world −Y — the apex is straight below the attachment and the levels
// from the apex to 3/4 of the lowest contact's height are horizontal circles
// centred on that vertical line — and the top still follows the proxy (no flat cap). The
// former bell with its flat cap (attach=surface) fails the same no-cap check,
// so the check can fail.
TEST(HangingAttached, AxisAlongGravityOnTiltedUndersides)
{
    for (double tilt : { 20.0, 55.0 }) {
        const OIIO::ImageBuf image = underside(tilt);
        const ProxySamples solid(image);
        const Hung h = hang(image, 90.5, 30.5, 1.2);
        ASSERT_TRUE(h.ok) << h.result.geterror();
        const dfx::TriangleMesh& mesh = h.result.meshes[0];
        expect_attached(mesh, solid, 1e-6, 2e-3);
        EXPECT_LT(exposed_flat_fraction(mesh, solid, 1e-6), 0.01) << tilt;
        std::printf("tilt %g: exposed flat fraction %.4f\n", tilt,
            exposed_flat_fraction(mesh, solid, 1e-6));
        const Imath::V3d apex(mesh.positions[size_t(48 * 32)]);
        const Imath::V3d centre(mesh.positions.back());
        EXPECT_NEAR(apex.x, centre.x, 1e-7) << tilt;
        EXPECT_NEAR(apex.z, centre.z, 1e-7) << tilt;
        double lowest_contact = 1e30;
        for (int v : mesh.contact_vertices)
            lowest_contact = std::min(lowest_contact, double(mesh.positions[size_t(v)].y));
        // From the apex up, the levels that are horizontal circles about the
        // vertical through the apex: they must reach 3/4 of the way from the
        // apex to the lowest contact vertex (the mesher shares one arc-length
        // distribution up to 0.9 of the shortest slice).
        int levels_checked = 0;
        double reached = apex.y;
        for (int i = 32; i >= 1; --i) {
            Imath::V3d mean(0);
            double y_min = 1e30, y_max = -1e30;
            for (int j = 0; j < 48; ++j) {
                const Imath::V3d q(mesh.positions[size_t((i - 1) * 48 + j)]);
                mean += q / 48.0;
                y_min = std::min(y_min, q.y), y_max = std::max(y_max, q.y);
            }
            if (y_max - y_min > 1e-8 || std::abs(mean.x - apex.x) > 1e-7
                || std::abs(mean.z - apex.z) > 1e-7)
                break;
            ++levels_checked;
            reached = y_max;
        }
        EXPECT_GE(reached - apex.y, 0.75 * (lowest_contact - apex.y)) << tilt;
        EXPECT_GT(levels_checked, 4) << tilt;

        dfx::HangingSettings legacy;
        legacy.attach = dfx::HangingAttach::Surface;
        const Hung old = hang(image, 90.5, 30.5, 1.2, legacy);
        ASSERT_TRUE(old.ok) << old.result.geterror();
        EXPECT_GT(exposed_flat_fraction(old.result.meshes[0], solid, 1e-6), 0.1) << tilt;
        std::printf("tilt %g: former exposed flat fraction %.4f\n", tilt,
            exposed_flat_fraction(old.result.meshes[0], solid, 1e-6));
    }
}

// Pointing at a stem (a horizontal cylinder) above its lower silhouette: the
// search walks down the column to the first pixel whose normal is within
// max_tilt (70°) of straight down, no further than that (the normal there
// is the first one past the limit), and the drop hangs from it.
TEST(HangingAttached, FromAStemFoundBelowThePointedPixel)
{
    const OIIO::ImageBuf image = stem(0.0, -0.3, 0.02);
    const ProxySamples solid(image);
    dfx::ProxySurface proxy;
    ASSERT_TRUE(proxy.init(image, nullptr));
    const double x = 100.5, y = 75.5; // on the stem's axis: the normal faces the camera
    Imath::V3d p0, n0;
    ASSERT_TRUE(proxy.sample(x, y, p0, n0));
    ASSERT_LT(std::abs(n0.y), 0.2);
    const Hung h = hang(image, x, y, 1.0);
    ASSERT_TRUE(h.ok) << h.result.geterror();
    const dfx::TriangleMesh& mesh = h.result.meshes[0];
    // The PROXY image holds the stem as tangent planes at pixel centres about
    // s = 1.1 mm apart; between them the blended planes the operator samples
    // depart from the cylinder by up to s²/(8R) = 7.6e-6 m: tolerance 1e-5 m
    // (1 % of the drop's radius), beyond the oracle's own d²/(2R).
    expect_attached(mesh, solid, 1e-5, 2e-3, 0.02);
    // Patch facets count as on the proxy within the curvature allowance of a
    // 2 mm sample spacing on the 20 mm stem, (2 mm)²/(2·20 mm) = 1e-4 m.
    EXPECT_LT(exposed_flat_fraction(mesh, solid, 1e-4), 0.01);
    std::printf("stem: exposed flat fraction %.4f\n", exposed_flat_fraction(mesh, solid, 1e-4));
    const double searched = h.result.report.max_search;
    EXPECT_GT(searched, 0.0);
    Imath::V3d pa, na, pb, nb;
    ASSERT_TRUE(proxy.sample(x, y + searched, pa, na));
    ASSERT_TRUE(proxy.sample(x, y + searched - 1, pb, nb));
    EXPECT_GE(-na.y, std::cos(deg(70)));
    EXPECT_LT(-nb.y, std::cos(deg(70)));
    // The patch centre is that proxy point.
    EXPECT_NEAR((Imath::V3d(mesh.positions.back()) - pa).length(), 0.0, 1e-6);
}

// Bad input, each a clear error naming the placement: the pointed pixel off
// the proxy; a face-on plane (nothing faces down within the search); a plane
// proxy's cut edge (the proxy ends, but not with an underside); a drop past
// the detach limit.
TEST(HangingAttached, BadInputErrors)
{
    struct Case {
        OIIO::ImageBuf image;
        double x, y, radius;
        const char* expect;
    };
    const auto face_on = make_proxy(W, H, plane(Imath::V3d(0, 0, -0.5), Imath::V3d(0, 0, 1)));
    const auto half = make_proxy(W, H, plane(Imath::V3d(0, 0, -0.5), Imath::V3d(0, 0, 1)),
        [](int, int y) { return y < 60; });
    const std::vector<Case> cases = {
        { half, 100.5, 100.5, 3, "is off the proxy" },
        { face_on, 100.5, 20.5, 3, "no underside within search = 80 px" },
        { half, 100.5, 40.5, 3, "the proxy ends 20 px below" },
        { underside(0.0), 100.5, 20.5, 40, "too large to hang" },
    };
    for (const Case& c : cases) {
        const Hung h = hang(c.image, c.x, c.y, c.radius);
        EXPECT_FALSE(h.ok) << c.expect;
        const std::string e = h.result.geterror();
        EXPECT_NE(e.find("placement 0"), std::string::npos) << e;
        EXPECT_NE(e.find(c.expect), std::string::npos) << e;
    }
}
