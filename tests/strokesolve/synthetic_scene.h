// SPDX-License-Identifier: Apache-2.0
// Synthetic scenes for the MaterialStrokeSolve tests: a PROXY image of a sphere or a
// horizontal cylinder ray-cast through the pinhole camera of camera.h (analytic
// normals and positions), a photo made with paper eq. 1 (docs/design.md §1 units) from
// known lights, albedos and specular, and a stroke image in the README encoding.
// This is the oracle: the solver must recover what we put in.
#pragma once

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <vector>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>

namespace strokesolve_test {

using Imath::V3d;
constexpr double k_pi = 3.14159265358979323846;

struct Shape {
    enum Kind { Sphere, Cylinder, Plane } kind = Sphere;
    V3d centre { 0, 0, -5 };
    double radius = 1.0; // sphere / cylinder
    double half_length = 2.0; // cylinder along world X
    V3d plane_normal { 0, 0, 1 };
};

struct Truth {
    std::array<double, 3> E { 3.0, 2.6, 2.2 }, L { 0.20, 0.26, 0.34 };
    V3d sundir = V3d(0.5, 0.7, 0.5).normalized();
    double alpha = 1.0;
    bool skydome = false;
    // Per material label (index = label): albedo and specular k.
    std::vector<std::array<double, 3>> albedo { { 0, 0, 0 }, { 0.30, 0.50, 0.20 },
        { 0.60, 0.40, 0.30 } };
    std::vector<double> k { 0, 0.0, 0.0 };
    std::array<double, 3> background { 0.05, 0.05, 0.05 }; ///< the photo off the shapes
};

struct Scene {
    int width = 128, height = 96;
    OIIO::ImageBuf photo, proxy, strokes;
    std::vector<int> label; // per pixel: material label, 0 none
    std::vector<bool> shadow; // per pixel
    std::vector<V3d> normal; // per pixel (0 off the shape)
    std::vector<double> coverage; // per pixel
};

// Ray-shape hit; false on a miss.
inline bool
hit(const Shape& s, const V3d& d, V3d& P, V3d& N)
{
    if (s.kind == Shape::Sphere) {
        // |t d − c|² = r²
        const double b = d.dot(s.centre), c = s.centre.dot(s.centre) - s.radius * s.radius;
        const double disc = b * b - c;
        if (disc < 0)
            return false;
        const double t = b - std::sqrt(disc);
        if (t <= 0)
            return false;
        P = t * d;
        N = (P - s.centre) / s.radius;
        return true;
    }
    if (s.kind == Shape::Cylinder) {
        // axis along X through centre: (t d_y − c_y)² + (t d_z − c_z)² = r²
        const double a = d.y * d.y + d.z * d.z;
        const double b = d.y * s.centre.y + d.z * s.centre.z;
        const double c = s.centre.y * s.centre.y + s.centre.z * s.centre.z - s.radius * s.radius;
        const double disc = b * b - a * c;
        if (a <= 0 || disc < 0)
            return false;
        const double t = (b - std::sqrt(disc)) / a;
        if (t <= 0)
            return false;
        P = t * d;
        if (std::abs(P.x - s.centre.x) > s.half_length)
            return false;
        N = V3d(0, P.y - s.centre.y, P.z - s.centre.z) / s.radius;
        return true;
    }
    // Plane through centre with normal plane_normal.
    const double denom = d.dot(s.plane_normal);
    if (std::abs(denom) < 1e-9)
        return false;
    const double t = s.centre.dot(s.plane_normal) / denom;
    if (t <= 0)
        return false;
    P = t * d;
    N = s.plane_normal;
    return true;
}

/// Nearest hit among several shapes; `id` is the index of the shape hit.
inline bool
hit_nearest(const std::vector<Shape>& shapes, const V3d& d, V3d& P, V3d& N, int& id)
{
    double best = std::numeric_limits<double>::infinity();
    id = -1;
    for (size_t i = 0; i < shapes.size(); ++i) {
        V3d p, n;
        if (hit(shapes[i], d, p, n) && p.length() < best) {
            best = p.length();
            P = p;
            N = n;
            id = int(i);
        }
    }
    return id >= 0;
}

using Labeller = std::function<int(int x, int y, const V3d& N, const V3d& P, int shape)>;

/// `labeller(x, y, N, P, shape)` returns the stroke label (0..255, README encoding).
/// The photo uses material max(1, label) (shadow labels: s_sun = 0) on every hit.
inline Scene
make_scene(const std::vector<Shape>& shapes, const Truth& truth, const Labeller& labeller,
    double noise_relative = 0.0, unsigned seed = 1, int width = 128, int height = 96,
    double hfov = 40.0, double pitch = 0.0)
{
    Scene sc;
    sc.width = width;
    sc.height = height;
    const dfx::Camera cam = dfx::make_camera(width, height, hfov, nullptr, pitch, 0);
    OIIO::ImageSpec pspec(width, height, 3, OIIO::TypeFloat);
    OIIO::ImageSpec xspec(width, height, 7, OIIO::TypeFloat);
    xspec.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    dfx::set_camera_metadata(xspec, hfov, pitch, 0);
    OIIO::ImageSpec sspec(width, height, 1, OIIO::TypeFloat);
    std::vector<float> photo(size_t(width) * height * 3, 0.0f),
        proxy(size_t(width) * height * 7, 0.0f), strokes(size_t(width) * height, 0.0f);
    sc.label.assign(size_t(width) * height, 0);
    sc.shadow.assign(size_t(width) * height, false);
    sc.normal.assign(size_t(width) * height, V3d(0, 0, 0));
    sc.coverage.assign(size_t(width) * height, 0.0);
    std::mt19937 rng(seed);
    std::normal_distribution<double> gauss(0.0, 1.0);
    const V3d l = truth.sundir.normalized();
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const size_t i = size_t(y) * width + x;
            V3d P, N;
            // Background: a constant (dim by default).
            for (int c = 0; c < 3; ++c)
                photo[i * 3 + c] = float(truth.background[c]);
            int shape_id;
            if (!hit_nearest(shapes, cam.ray_direction(x + 0.5, y + 0.5), P, N, shape_id))
                continue;
            N = N.normalized();
            for (int k = 0; k < 3; ++k) {
                proxy[i * 7 + k] = float(N[k]);
                proxy[i * 7 + 3 + k] = float(P[k]);
            }
            proxy[i * 7 + 6] = 1.0f;
            sc.normal[i] = N;
            sc.coverage[i] = 1.0;
            const int label = labeller(x, y, N, P, shape_id);
            const int material = label > 128 ? label - 128 : label;
            const bool in_shadow = label > 128;
            sc.label[i] = material;
            sc.shadow[i] = in_shadow;
            strokes[i] = float(label / 255.0);
            // Photo by eq. 1 everywhere on the shape; material 1 where not labelled.
            const int m = material > 0 ? material : 1;
            const double s_sun = in_shadow ? 0.0 : 1.0;
            const double cos_l = std::max(0.0, N.dot(l));
            const double C = truth.skydome ? 0.5 * k_pi * (1.0 + N.y) : k_pi;
            const V3d h = (l + (-P).normalized()).normalized();
            const double spec = std::pow(std::max(0.0, N.dot(h)), truth.alpha);
            for (int c = 0; c < 3; ++c) {
                double v = truth.albedo[m][c] / k_pi * (truth.E[c] * cos_l * s_sun + C * truth.L[c])
                    + truth.k[m] * spec * s_sun * truth.E[c];
                if (noise_relative > 0)
                    v *= 1.0 + noise_relative * gauss(rng);
                photo[i * 3 + c] = float(v);
            }
        }
    sc.photo.reset(pspec);
    sc.photo.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, photo.data());
    sc.proxy.reset(xspec);
    sc.proxy.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, proxy.data());
    sc.strokes.reset(sspec);
    sc.strokes.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, strokes.data());
    return sc;
}

/// One shape; `labeller(x, y, N, P)`.
inline Scene
make_scene(const Shape& shape, const Truth& truth,
    const std::function<int(int, int, const V3d&, const V3d&)>& labeller,
    double noise_relative = 0.0, unsigned seed = 1, int width = 128, int height = 96,
    double hfov = 40.0)
{
    return make_scene(
        std::vector<Shape> { shape }, truth,
        [&](int x, int y, const V3d& N, const V3d& P, int) { return labeller(x, y, N, P); },
        noise_relative, seed, width, height, hfov);
}

/// The three test proxies shared by the suites, 5 m in front of the camera.
inline Shape
sphere()
{
    Shape s;
    s.kind = Shape::Sphere;
    s.centre = V3d(0, 0, -5);
    s.radius = 1.0;
    return s;
}

inline Shape
plane()
{
    Shape s;
    s.kind = Shape::Plane;
    s.centre = V3d(0, 0, -5);
    s.plane_normal = V3d(0, 0, 1);
    return s;
}

inline Shape
cylinder()
{
    Shape s;
    s.kind = Shape::Cylinder;
    s.centre = V3d(0, 0, -5);
    s.radius = 0.8;
    s.half_length = 1.4;
    return s;
}

} // namespace strokesolve_test
