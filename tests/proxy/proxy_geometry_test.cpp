// SPDX-License-Identifier: Apache-2.0
// ProxyGeometry tests. Oracles:
//  - normals and positions: the closed-form ray/shape intersection written out
//    again here (sphere, cylinder, plane) and, for the spindle, the normal of its
//    parametric surface (cross product of the two tangents) — not the code's
//    implicit-gradient formula;
//  - coverage: the exact area of the pixel square inside the projected
//    silhouette, which is a circle for a sphere on the optical axis (radius
//    f·tan(asin(R/d))), two straight lines for a cylinder parallel to the image
//    plane, and the horizon line y = f·cot(tilt) for a tilted plane; computed by
//    integrating the exact chord length over 4000 sub-columns per pixel (error
//    < 1e-6, far below the 1/64 the issue allows).
// Float storage of the outputs bounds the agreement at ~1e-7 relative, so the
// 1e-5 the issue asks for is a real check.
#include <array>
#include <cmath>
#include <string>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebufalgo.h>

#include <dfx/camera.h>
#include <dfx/latlong.h>

#include "proxy_geometry.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace {

dfx::Params
params_of(std::initializer_list<std::pair<const char*, const char*>> values)
{
    static dfx::ProxyGeometryOp op;
    dfx::Params p(&op.decl());
    for (const auto& [k, v] : values) {
        std::string why;
        EXPECT_TRUE(p.set(k, v, &why)) << why;
    }
    return p;
}

struct Render {
    dfx::Camera cam;
    dfx::ProxyShape shape;
    ImageBuf image;
};

Render
render(int w, int h, double hfov, dfx::Params params, int nthreads = 0, double pitch = 0,
    double roll = 0)
{
    Render r;
    r.cam = dfx::make_camera(w, h, hfov, nullptr, pitch, roll);
    std::string why;
    dfx::ProxySettings settings;
    EXPECT_TRUE(dfx::proxy_params().parse(params, settings, &why)) << why;
    EXPECT_TRUE(dfx::proxy_shape_from_settings(r.cam, settings, r.shape, &why)) << why;
    EXPECT_TRUE(dfx::render_proxy(r.image, r.cam, r.shape, settings.samples, {}, nthreads))
        << r.image.geterror();
    return r;
}

V3d
channel3(const ImageBuf& img, int x, int y, int c0)
{
    float v[7];
    img.getpixel(x, y, v, 7);
    return V3d(v[c0], v[c0 + 1], v[c0 + 2]);
}

float
coverage(const ImageBuf& img, int x, int y)
{
    float v[7];
    img.getpixel(x, y, v, 7);
    return v[6];
}

// Area of the pixel [x,x+1]×[y,y+1] inside the circle (cx, cy, radius), by
// exact chord lengths integrated over `n` sub-columns (midpoint rule).
double
circle_pixel_area(double cx, double cy, double radius, int x, int y, int n = 4000)
{
    double area = 0;
    for (int k = 0; k < n; ++k) {
        const double px = x + (k + 0.5) / n, dx = px - cx;
        if (std::abs(dx) >= radius)
            continue;
        const double half = std::sqrt(radius * radius - dx * dx);
        const double lo = std::max(double(y), cy - half), hi = std::min(double(y + 1), cy + half);
        area += std::max(0.0, hi - lo) / n;
    }
    return area;
}

// Area of the row [y, y+1] between the lines y_top and y_bottom.
double
band_pixel_area(double y_top, double y_bottom, int y)
{
    return std::max(0.0, std::min(double(y + 1), y_bottom) - std::max(double(y), y_top));
}

TEST(ProxyGeometry, SphereNormalsPositionsAndCoverage)
{
    // Sphere on the optical axis: its silhouette is a circle of radius f·tan(asin(R/d)).
    const int w = 96, h = 64;
    Render r = render(
        w, h, 40.0, params_of({ { "shape", "sphere" }, { "radius", "20" }, { "depth", "0.3" } }));
    const double d = 0.3, R = 20 * d / r.cam.focal_pixels;
    const V3d centre(0, 0, -d);
    const double image_radius = r.cam.focal_pixels * std::tan(std::asin(R / d));
    double worst_cov = 0, worst_n = 0, worst_p = 0;
    int partial = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double a = coverage(r.image, x, y);
            const double exact = circle_pixel_area(0.5 * w, 0.5 * h, image_radius, x, y);
            worst_cov = std::max(worst_cov, std::abs(a - exact));
            partial += a > 0 && a < 1;
            const V3d n = channel3(r.image, x, y, 0), p = channel3(r.image, x, y, 3);
            if (a == 0) {
                EXPECT_EQ(n, V3d(0, 0, 0));
                EXPECT_EQ(p, V3d(0, 0, 0));
                continue;
            }
            // Closed form: the position is on the sphere, the normal is radial.
            worst_p = std::max(worst_p, std::abs((p - centre).length() - R));
            worst_n = std::max(worst_n, (n - (p - centre) / R).length());
            EXPECT_NEAR(n.length(), 1.0, 1e-6);
            if (a == 1) { // the centre ray's hit: the closed-form ray/sphere root
                const V3d dir = r.cam.ray_direction(x + 0.5, y + 0.5);
                const double b = dir.dot(centre);
                const double t = b - std::sqrt(b * b - (centre.length2() - R * R));
                EXPECT_LT((p - t * dir).length(), 1e-6 * d);
            }
        }
    EXPECT_GT(partial, 50); // there is a silhouette to test
    EXPECT_LE(worst_cov, 1.0 / 64.0); // the bound
    EXPECT_LE(worst_cov, 2e-3); // what the linear sub-grid gives (measured 1e-4 order)
    EXPECT_LE(worst_n, 1e-5);
    EXPECT_LE(worst_p, 1e-6 * d);
    std::printf(
        "sphere: max |coverage - exact| = %.2e, max normal error %.2e\n", worst_cov, worst_n);
}

TEST(ProxyGeometry, CylinderParallelToImagePlane)
{
    // Axis along image x through the centre row, ends far outside the image: the
    // silhouette is the two rows y = H/2 ± f·tan(asin(R/d)).
    const int w = 80, h = 60;
    Render r = render(w, h, 50.0,
        params_of({ { "shape", "cylinder" }, { "p0", "-200,30" }, { "p1", "280,30" },
            { "radius", "17.3" }, { "depth", "0.5" } }));
    const double d = 0.5, R = 17.3 * d / r.cam.focal_pixels;
    const double half = r.cam.focal_pixels * std::tan(std::asin(R / d));
    double worst_cov = 0, worst_n = 0, worst_p = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double a = coverage(r.image, x, y);
            worst_cov = std::max(worst_cov, std::abs(a - band_pixel_area(30 - half, 30 + half, y)));
            if (a == 0)
                continue;
            const V3d n = channel3(r.image, x, y, 0), p = channel3(r.image, x, y, 3);
            // Closed form: axis is the world line y = 0, z = −d (camera unrotated).
            const V3d radial(0, p.y, p.z + d);
            worst_p = std::max(worst_p, std::abs(radial.length() - R));
            worst_n = std::max(worst_n, (n - radial / R).length());
            EXPECT_GT(n.z, -1e-6); // faces the camera
        }
    EXPECT_LE(worst_cov, 1.0 / 64.0);
    EXPECT_LE(worst_cov, 1e-4); // straight silhouette: linear interpolation is exact
    EXPECT_LE(worst_n, 1e-5);
    EXPECT_LE(worst_p, 1e-6 * d);
}

TEST(ProxyGeometry, CylinderEndsAreOpenAndAxisCanTilt)
{
    // A short diagonal cylinder: inside its ends the pixels are covered, beyond
    // an end (along the axis) nothing is.
    const int w = 64, h = 64;
    Render r = render(w, h, 45.0,
        params_of(
            { { "shape", "cylinder" }, { "p0", "16,48" }, { "p1", "48,16" }, { "radius", "6" } }));
    EXPECT_EQ(coverage(r.image, 32, 32), 1.0f);
    EXPECT_EQ(coverage(r.image, 4, 60), 0.0f); // past p0 along the axis
    EXPECT_EQ(coverage(r.image, 60, 4), 0.0f); // past p1
    EXPECT_EQ(coverage(r.image, 8, 8), 0.0f); // beside the axis, beyond the radius
    // The normal at the axis centre pixel faces the camera: (0, 0, 1) up to the
    // pixel's small off-axis angle.
    EXPECT_GT(channel3(r.image, 32, 32, 0).z, 0.99);
}

TEST(ProxyGeometry, CylinderAxisRecedesWithDepth1)
{
    // depth1 puts the p1 end at another depth. Oracle: the axis is the world line
    // through the camera-space points of p0 at depth and p1 at depth1 (pinhole,
    // written out here: ((x − W/2)·d/f, (H/2 − y)·d/f, −d)); every covered pixel's
    // P lies at distance R from it, N is the unit radial direction, and the pixel
    // of the axis point at p1 projects back to p1 (the far end looks thinner).
    const int w = 96, h = 64;
    const double d0 = 0.5, d1 = 0.9;
    Render r = render(w, h, 40.0,
        params_of({ { "shape", "cylinder" }, { "p0", "-40,20" }, { "p1", "130,44" },
            { "radius", "6" }, { "depth", "0.5" }, { "depth1", "0.9" } }));
    const double f = r.cam.focal_pixels, R = 6 * d0 / f;
    auto at = [&](double x, double y, double d) {
        return V3d((x - 0.5 * w) * d / f, (0.5 * h - y) * d / f, -d);
    };
    const V3d a = at(-40, 20, d0), b = at(130, 44, d1), u = (b - a).normalized();
    double worst_p = 0, worst_n = 0;
    int covered_left = 0, covered_right = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double cov = coverage(r.image, x, y);
            if (cov < 1.0f)
                continue;
            (x < w / 2 ? covered_left : covered_right) += 1;
            const V3d n = channel3(r.image, x, y, 0), p = channel3(r.image, x, y, 3);
            const V3d radial = (p - a) - (p - a).dot(u) * u;
            worst_p = std::max(worst_p, std::abs(radial.length() - R));
            worst_n = std::max(worst_n, (n - radial / radial.length()).length());
        }
    EXPECT_LE(worst_p, 1e-6 * d1);
    EXPECT_LE(worst_n, 1e-5);
    // The same radius in metres covers fewer pixels where the axis is farther.
    EXPECT_GT(covered_left, covered_right);
    // A radius that would put the camera inside the far end is refused.
    dfx::ProxySettings settings;
    std::string why;
    ASSERT_TRUE(dfx::proxy_params().parse(
        params_of({ { "shape", "cylinder" }, { "p0", "10,10" }, { "p1", "80,50" },
            { "radius", "40" }, { "depth", "0.5" }, { "depth1", "0.001" } }),
        settings, &why))
        << why;
    dfx::ProxyShape shape;
    EXPECT_FALSE(dfx::proxy_shape_from_settings(r.cam, settings, shape, &why));
    EXPECT_NE(why.find("depth1"), std::string::npos) << why;
}

TEST(ProxyGeometry, PlaneNormalAndHorizonCoverage)
{
    // Plane tilted 75° (normal towards camera +Y): its horizon is the image row
    // y = H/2 − f·cot(75°); pixels below it are covered.
    const int w = 64, h = 48;
    Render r = render(
        w, h, 60.0, params_of({ { "shape", "plane" }, { "tilt", "75" }, { "depth", "1" } }));
    const double t = 75.0 * dfx::k_pi / 180.0;
    const double horizon = 0.5 * h - r.cam.focal_pixels / std::tan(t);
    const V3d n_exact(0, std::sin(t), std::cos(t));
    const V3d p0(0, 0, -1);
    double worst_cov = 0, worst_n = 0, worst_p = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double a = coverage(r.image, x, y);
            worst_cov = std::max(worst_cov, std::abs(a - band_pixel_area(horizon, 1e9, y)));
            if (a == 0)
                continue;
            worst_n = std::max(worst_n, (channel3(r.image, x, y, 0) - n_exact).length());
            // On the plane: n·(p − p0) = 0 (relative to the distance of the point).
            const V3d p = channel3(r.image, x, y, 3);
            worst_p = std::max(worst_p, std::abs(n_exact.dot(p - p0)) / p.length());
        }
    EXPECT_LE(worst_cov, 1e-4);
    EXPECT_LE(worst_n, 1e-6);
    EXPECT_LE(worst_p, 1e-6);
    // Yaw turns the normal towards camera +X.
    Render y = render(16, 16, 60.0, params_of({ { "shape", "plane" }, { "yaw", "30" } }));
    const V3d n = channel3(y.image, 8, 8, 0);
    EXPECT_NEAR(n.x, 0.5, 1e-6);
    EXPECT_NEAR(n.y, 0.0, 1e-6);
    EXPECT_NEAR(n.z, std::sqrt(3.0) / 2.0, 1e-6);
}

TEST(ProxyGeometry, SpindleMatchesItsParametricSurface)
{
    // Spindle along image x: r(u) = R·sin(πu)^k. Oracle: the parametric surface
    // S(u, θ) = A + uL·a + r(u)(cos θ·b + sin θ·c); its normal is ∂S/∂u × ∂S/∂θ
    // (central differences, step 1e-6), the hit's (u, θ) from its position.
    const int w = 96, h = 48;
    // k = 0.5 (round, infinite r' at the tips), 1 and 2, 3 (needle tips: convex
    // profile pieces near the ends, marched there).
    for (const char* k : { "0.5", "1", "2", "3" }) {
        Render r = render(w, h, 40.0,
            params_of({ { "shape", "spindle" }, { "p0", "8,24" }, { "p1", "88,24" },
                { "radius", "14" }, { "exponent", k } }));
        const double kk = std::atof(k);
        const V3d A = r.shape.point, B = r.shape.axis_end;
        const double L = (B - A).length(), R = r.shape.radius;
        const V3d a = (B - A) / L, b(0, 1, 0), c = a.cross(b);
        auto S = [&](double u, double th) {
            return A + u * L * a
                + R * std::pow(std::sin(dfx::k_pi * u), kk) * (std::cos(th) * b + std::sin(th) * c);
        };
        double worst_n = 0, worst_p = 0;
        int covered = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                if (coverage(r.image, x, y) < 1)
                    continue;
                ++covered;
                const V3d n = channel3(r.image, x, y, 0), p = channel3(r.image, x, y, 3);
                const V3d rel = p - A;
                const double u = rel.dot(a) / L;
                const V3d radial = rel - rel.dot(a) * a;
                const double th = std::atan2(radial.dot(c), radial.dot(b));
                worst_p = std::max(
                    worst_p, std::abs(radial.length() - R * std::pow(std::sin(dfx::k_pi * u), kk)));
                if (u < 0.05 || u > 0.95)
                    continue; // finite differences are poor near the tips
                const double e = 1e-6;
                V3d nu = (S(u + e, th) - S(u - e, th)).cross(S(u, th + e) - S(u, th - e));
                nu.normalize();
                if (nu.dot(radial) < 0)
                    nu = -nu; // outward
                worst_n = std::max(worst_n, (n - nu).length());
            }
        EXPECT_GT(covered, 300) << "k=" << k;
        EXPECT_LE(worst_p, 1e-6 * 0.3) << "k=" << k; // float positions at depth 0.3 m
        EXPECT_LE(worst_n, 1e-5) << "k=" << k;
        // Pointed ends: nothing beyond p0/p1, coverage thins towards the tips.
        EXPECT_EQ(coverage(r.image, 4, 24), 0.0f);
        EXPECT_EQ(coverage(r.image, 48, 24), 1.0f);
    }
}

// Clip a polygon to the pixel square [x, x+1]×[y, y+1] (Sutherland–Hodgman) and
// return the area inside (shoelace).
double
polygon_pixel_area(const std::vector<std::array<double, 2>>& polygon, int x, int y)
{
    std::vector<std::array<double, 2>> poly = polygon, next;
    auto clip = [&](int axis, double bound, bool keep_below) {
        next.clear();
        const size_t n = poly.size();
        for (size_t i = 0; i < n; ++i) {
            const auto& p = poly[i];
            const auto& q = poly[(i + 1) % n];
            const bool pin = keep_below ? p[axis] <= bound : p[axis] >= bound;
            const bool qin = keep_below ? q[axis] <= bound : q[axis] >= bound;
            if (pin)
                next.push_back(p);
            if (pin != qin) {
                const double f = (bound - p[axis]) / (q[axis] - p[axis]);
                next.push_back({ p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]) });
            }
        }
        poly.swap(next);
    };
    clip(0, x, false);
    clip(0, x + 1, true);
    clip(1, y, false);
    clip(1, y + 1, true);
    double area = 0;
    for (size_t i = 0; i < poly.size(); ++i) {
        const auto& p = poly[i];
        const auto& q = poly[(i + 1) % poly.size()];
        area += p[0] * q[1] - q[0] * p[1];
    }
    return 0.5 * std::abs(area);
}

TEST(ProxyGeometry, SpindleCoverageMatchesItsContourPolygon)
{
    // Oracle: for a convex spindle (k ≤ 1) the outline seen from the camera is the
    // projection of its contour generator, the points of S(u, θ) where the normal is
    // perpendicular to the view ray: with C(u) = A + uL·a and e(θ) = cos θ·b + sin θ·c,
    // n·S = 0 ⇔ (b·C) cos θ + (c·C) sin θ = (r'(u)/L)(a·C) − r(u), solved for the two
    // θ of each of 4000 values of u and projected (camera.h project). Coverage of
    // each pixel = area of that polygon inside the pixel (exact clipping). Bound:
    // 1/64 per pixel (issue 3), on a tilted axis so the silhouette takes every slope.
    const int w = 96, h = 64;
    for (const char* k : { "1", "0.5" }) {
        Render r = render(w, h, 40.0,
            params_of({ { "shape", "spindle" }, { "p0", "9,52" }, { "p1", "86,11" },
                { "radius", "13" }, { "exponent", k } }));
        const double kk = std::atof(k);
        const V3d A = r.shape.point, B = r.shape.axis_end;
        const double L = (B - A).length(), R = r.shape.radius;
        const V3d a = (B - A) / L;
        const V3d b = (std::abs(a.y) < 0.9 ? V3d(0, 1, 0) : V3d(1, 0, 0)).cross(a).normalized();
        const V3d c = a.cross(b);
        std::vector<std::array<double, 2>> plus, minus;
        const int steps = 4000;
        for (int i = 1; i < steps; ++i) {
            const double u = double(i) / steps;
            const double sn = std::sin(dfx::k_pi * u);
            const double ru = R * std::pow(sn, kk);
            const double dr = R * kk * dfx::k_pi * std::pow(sn, kk - 1.0) * std::cos(dfx::k_pi * u);
            const V3d C = A + u * L * a;
            const double beta = b.dot(C), gamma = c.dot(C), rhs = (dr / L) * a.dot(C) - ru;
            const double m = std::hypot(beta, gamma);
            if (!(std::abs(rhs) < m))
                continue; // no contour point on this circle (near a rounded tip)
            const double phi = std::atan2(gamma, beta), half = std::acos(rhs / m);
            for (int side : { 1, -1 }) {
                const double th = phi + side * half;
                const V3d S = C + ru * (std::cos(th) * b + std::sin(th) * c);
                double px, py;
                ASSERT_TRUE(r.cam.project(S, px, py));
                (side > 0 ? plus : minus).push_back({ px, py });
            }
        }
        // The two branches meet where the contour closes: at the tip for a pointed
        // end (k = 1, up to a sliver of u < 1/4000), before it on a rounded cap
        // (k = 0.5), so the polygon is one branch then the other reversed.
        std::vector<std::array<double, 2>> polygon(plus.begin(), plus.end());
        polygon.insert(polygon.end(), minus.rbegin(), minus.rend());
        double worst = 0, total = 0, total_truth = 0, worst_truth = 0, worst_got = 0;
        int worst_x = -1, worst_y = -1;
        int partial = 0;
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const double truth = polygon_pixel_area(polygon, x, y);
                const double got = coverage(r.image, x, y);
                if (std::abs(got - truth) > worst) {
                    worst = std::abs(got - truth);
                    worst_x = x, worst_y = y, worst_truth = truth, worst_got = got;
                }
                total += got, total_truth += truth;
                partial += truth > 0 && truth < 1;
            }
        std::printf("spindle k=%s: %d silhouette pixels, max coverage error %.2e (pixel %d,%d: "
                    "%.4f vs %.4f), area %.2f vs %.2f px\n",
            k, partial, worst, worst_x, worst_y, worst_got, worst_truth, total, total_truth);
        EXPECT_GT(partial, 150) << "k=" << k;
        EXPECT_LE(worst, 1.0 / 64.0) << "k=" << k;
    }
}

TEST(ProxyGeometry, PitchRotatesTheWorldNormals)
{
    // Camera pitched up 20°: a plane facing the camera has world normal
    // world_from_camera·(0,0,1) = (0, −sin 20°, cos 20°).
    Render r = render(16, 16, 50.0, params_of({ { "shape", "plane" } }), 0, 20.0, 0.0);
    const V3d n = channel3(r.image, 8, 8, 0);
    const double p = 20.0 * dfx::k_pi / 180.0;
    EXPECT_NEAR(n.x, 0.0, 1e-6);
    EXPECT_NEAR(n.y, -std::sin(p), 1e-6);
    EXPECT_NEAR(n.z, std::cos(p), 1e-6);
}

TEST(ProxyGeometry, DeterministicForAnyThreadCount)
{
    auto params = params_of({ { "shape", "spindle" }, { "p0", "5,30" }, { "p1", "70,10" },
        { "radius", "12" }, { "exponent", "1.5" } });
    Render one = render(80, 40, 50.0, params, 1), many = render(80, 40, 50.0, params, 4);
    const auto cmp = OIIO::ImageBufAlgo::compare(one.image, many.image, 0.0f, 0.0f);
    EXPECT_EQ(cmp.nfail, 0u);
    EXPECT_EQ(cmp.maxerror, 0.0);
}

// ---------------------------------------------------------------------------
// The operator: metadata, camera sources, bad input
// ---------------------------------------------------------------------------

dfx::Item
photo_item(int w, int h, float focal_35mm = 0)
{
    OIIO::ImageSpec spec(w, h, 3, OIIO::TypeFloat);
    if (focal_35mm > 0)
        spec.attribute("Exif:FocalLengthIn35mmFilm", focal_35mm);
    spec.attribute("dfx:custom", "kept");
    ImageBuf buf(spec);
    OIIO::ImageBufAlgo::fill(buf, { 0.5f, 0.5f, 0.5f });
    return dfx::Item::colour(std::move(buf), "lin_rec709", "photo");
}

bool
run_op(const dfx::Item& photo, dfx::Params params, dfx::OpContext& ctx, std::vector<dfx::Item>& out)
{
    dfx::ProxyGeometryOp op;
    return op.run(ctx, { photo }, params, out);
}

TEST(ProxyGeometryOp, WritesLayoutAndCameraMetadata)
{
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    // EXIF 35 mm-equivalent focal length 85 mm → hfov = 2·atan(36/170).
    ASSERT_TRUE(run_op(photo_item(40, 30, 85.0f),
        params_of({ { "shape", "sphere" }, { "radius", "8" }, { "pitch", "5" } }), ctx, out))
        << ctx.error;
    ASSERT_EQ(out.size(), 1u);
    EXPECT_TRUE(out[0].is_data);
    const OIIO::ImageSpec& s = out[0].image->spec();
    EXPECT_EQ(s.width, 40);
    EXPECT_EQ(s.height, 30);
    ASSERT_EQ(s.nchannels, 7);
    const char* names[] = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    for (int c = 0; c < 7; ++c)
        EXPECT_EQ(s.channelnames[c], names[c]);
    EXPECT_NEAR(
        s.get_float_attribute("dfx:hfov"), 2.0 * std::atan(36.0 / 170.0) * 180.0 / dfx::k_pi, 1e-4);
    EXPECT_FLOAT_EQ(s.get_float_attribute("dfx:pitch"), 5.0f);
    EXPECT_FLOAT_EQ(s.get_float_attribute("dfx:roll"), 0.0f);
    EXPECT_NE(s.get_string_attribute("dfx:proxy").find("sphere"), std::string::npos);
    EXPECT_EQ(s.get_string_attribute("dfx:custom"), "kept"); // photo's dfx: metadata flows on
    // The photo's dfx:hfov is used when no parameter is given; a parameter overrides it.
    dfx::Item tagged = photo_item(40, 30);
    tagged.image->specmod().attribute("dfx:hfov", 33.0f);
    ASSERT_TRUE(run_op(tagged, params_of({ { "shape", "plane" } }), ctx, out));
    EXPECT_FLOAT_EQ(out[0].image->spec().get_float_attribute("dfx:hfov"), 33.0f);
    ASSERT_TRUE(run_op(tagged, params_of({ { "shape", "plane" }, { "hfov", "20" } }), ctx, out));
    EXPECT_FLOAT_EQ(out[0].image->spec().get_float_attribute("dfx:hfov"), 20.0f);
    // No EXIF, no parameter: a 50 mm lens.
    ASSERT_TRUE(run_op(photo_item(40, 30), params_of({ { "shape", "plane" } }), ctx, out));
    EXPECT_NEAR(out[0].image->spec().get_float_attribute("dfx:hfov"),
        2.0 * std::atan(36.0 / 100.0) * 180.0 / dfx::k_pi, 1e-4);
}

TEST(ProxyGeometryOp, BadInputIsAClearError)
{
    const dfx::Item photo = photo_item(40, 30);
    struct Case {
        std::initializer_list<std::pair<const char*, const char*>> params;
        const char* expected;
    };
    const Case cases[] = {
        { { { "shape", "cylinder" }, { "p1", "30,5" }, { "radius", "4" } }, "p0" },
        { { { "shape", "cylinder" }, { "p0", "30,5" }, { "p1", "30,5" }, { "radius", "4" } },
            "same point" },
        { { { "shape", "sphere" } }, "radius" },
        { { { "shape", "spindle" }, { "p0", "1,1" }, { "p1", "30,5" } }, "radius" },
        { { { "shape", "sphere" }, { "radius", "1000" } }, "contain the camera" },
    };
    for (const Case& c : cases) {
        dfx::OpContext ctx;
        std::vector<dfx::Item> out;
        EXPECT_FALSE(run_op(photo, params_of(c.params), ctx, out));
        EXPECT_NE(ctx.error.find(c.expected), std::string::npos) << ctx.error;
        EXPECT_TRUE(out.empty());
    }
    // Out-of-range values are refused by the declaration itself.
    static dfx::ProxyGeometryOp op;
    dfx::Params p(&op.decl());
    std::string why;
    EXPECT_FALSE(p.set("tilt", "90", &why));
    EXPECT_FALSE(p.set("p0", "1,2,3", &why));
    EXPECT_FALSE(p.set("shape", "cube", &why));
    // A shape entirely outside the photo: a stated warning, coverage 0, no NaN.
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(run_op(photo,
        params_of({ { "shape", "sphere" }, { "center", "-200,-200" }, { "radius", "5" } }), ctx,
        out));
    ASSERT_EQ(ctx.warnings.size(), 1u);
    EXPECT_NE(ctx.warnings[0].find("covers no pixel"), std::string::npos);
    const auto stats = OIIO::ImageBufAlgo::computePixelStats(*out[0].image);
    for (int c = 0; c < 7; ++c) {
        EXPECT_EQ(stats.nancount[c], 0u);
        EXPECT_EQ(stats.max[c], 0.0f);
    }
}

TEST(ProxyGeometry, ClippedSquareArea)
{
    // Closed forms: a vertical cut at x = 0.25 (g = x − 0.25) leaves 0.25; a
    // diagonal cut g = x + y − 1 leaves the half-square.
    EXPECT_NEAR(dfx::clipped_square_area(-0.25, 0.75, 0.75, -0.25), 0.25, 1e-15);
    EXPECT_NEAR(dfx::clipped_square_area(-1, 0, 1, 0), 0.5, 1e-15);
    EXPECT_EQ(dfx::clipped_square_area(-1, -1, -1, -1), 1.0);
    EXPECT_EQ(dfx::clipped_square_area(1, 1, 1, 1), 0.0);
    // One corner in: g = x + y − 0.5 → triangle of area 1/8.
    EXPECT_NEAR(dfx::clipped_square_area(-0.5, 0.5, 1.5, 0.5), 0.125, 1e-15);
}

} // namespace
