// SPDX-License-Identifier: Apache-2.0
// Fixtures shared by the mesh operators' tests (resting, hanging, smooth):
// proxies built in closed form (a plane facing the camera, a tilted plane, a
// vertical cylinder) in the PROXY layout, and checks of a mesh's normals and
// triangles.
#pragma once

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/layouts.h>
#include <dfx/mesh.h>

namespace fixtures {

constexpr double k_hfov = 40.0;

/// Analytic surface: returns false when the ray misses; fills the hit point
/// and the unit normal facing the camera.
using Surface = std::function<bool(const Imath::V3d& ray, Imath::V3d& p, Imath::V3d& n)>;

inline Surface
plane(const Imath::V3d& point, const Imath::V3d& normal)
{
    return [=](const Imath::V3d& ray, Imath::V3d& p, Imath::V3d& n) {
        const double denom = ray.dot(normal);
        if (std::abs(denom) < 1e-9)
            return false;
        const double t = point.dot(normal) / denom;
        if (t <= 0)
            return false;
        p = t * ray;
        n = normal.dot(ray) < 0 ? normal : -normal;
        return true;
    };
}

/// Cylinder of radius `radius` about the line through `centre` along the
/// unit `axis`; the near side.
inline Surface
cylinder(const Imath::V3d& centre, const Imath::V3d& axis, double radius)
{
    return [=](const Imath::V3d& ray, Imath::V3d& p, Imath::V3d& n) {
        // |perp(t·ray − c)| = radius, perp(v) = v − (v·axis)·axis
        const Imath::V3d d = ray - ray.dot(axis) * axis, c = centre - centre.dot(axis) * axis;
        const double a = d.dot(d);
        const double b = -2.0 * d.dot(c);
        const double cc = c.dot(c) - radius * radius;
        const double disc = b * b - 4 * a * cc;
        if (disc < 0 || a < 1e-18)
            return false;
        const double t = (-b - std::sqrt(disc)) / (2 * a);
        if (t <= 0)
            return false;
        p = t * ray;
        const Imath::V3d r = p - centre;
        n = (r - r.dot(axis) * axis).normalized();
        return true;
    };
}

/// Cylinder with a vertical axis (world Y) through `centre`, radius `radius`;
/// the near side.
inline Surface
vertical_cylinder(const Imath::V3d& centre, double radius)
{
    return cylinder(centre, Imath::V3d(0, 1, 0), radius);
}

/// PROXY image of a surface seen by the test camera (hfov 40°, no pitch/roll):
/// N, P at the pixel-centre ray, A = 1 where it hits (coverage_fn may cut it).
inline OIIO::ImageBuf
make_proxy(
    int w, int h, const Surface& surface, const std::function<bool(int, int)>& covered = nullptr)
{
    const dfx::Camera cam = dfx::make_camera(w, h, k_hfov, nullptr, 0, 0);
    OIIO::ImageSpec spec(w, h, 7, OIIO::TypeFloat);
    spec.channelnames = dfx::k_proxy_layout.channel_names();
    dfx::set_camera_metadata(spec, k_hfov, 0, 0);
    OIIO::ImageBuf buf(spec);
    std::vector<float> v(size_t(w) * h * 7, 0.0f);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            Imath::V3d p, n;
            if (!surface(cam.ray_direction(x + 0.5, y + 0.5), p, n))
                continue;
            if (covered && !covered(x, y))
                continue;
            float* px = &v[(size_t(y) * w + x) * 7];
            px[0] = float(n.x), px[1] = float(n.y), px[2] = float(n.z);
            px[3] = float(p.x), px[4] = float(p.y), px[5] = float(p.z);
            px[6] = 1.0f;
        }
    buf.set_pixels(buf.roi(), OIIO::TypeFloat, v.data());
    return buf;
}

inline bool
normals_agree_with_faces(const dfx::TriangleMesh& mesh, std::string* why)
{
    // Each vertex normal must point to the same side as the area-weighted
    // normal of its faces (smooth shading consistent with the winding).
    // Contact vertices sit on the crease and carry the visible side's normal,
    // so they are checked against their faces that are not on the base.
    if (mesh.normals.size() != mesh.positions.size()) {
        *why = "no per-vertex normals";
        return false;
    }
    std::vector<uint8_t> contact(mesh.positions.size(), 0);
    for (int v : mesh.contact_vertices)
        contact[size_t(v)] = 1;
    std::vector<Imath::V3d> all(mesh.positions.size(), Imath::V3d(0)), visible = all;
    for (const auto& t : mesh.triangles) {
        const Imath::V3d a(mesh.positions[t[0]]), b(mesh.positions[t[1]]), c(mesh.positions[t[2]]);
        const Imath::V3d an = (b - a).cross(c - a);
        const bool base = contact[size_t(t[0])] && contact[size_t(t[1])] && contact[size_t(t[2])];
        for (int k = 0; k < 3; ++k) {
            all[size_t(t[k])] += an;
            if (!base)
                visible[size_t(t[k])] += an;
        }
    }
    for (size_t v = 0; v < all.size(); ++v) {
        const Imath::V3d n(mesh.normals[v]);
        if (!(std::abs(n.length() - 1.0) < 1e-4)) {
            *why = "normal " + std::to_string(v) + " is not unit";
            return false;
        }
        const Imath::V3d& ref = contact[v] && visible[v].length() > 0 ? visible[v] : all[v];
        if (n.dot(ref) <= 0) {
            *why = "normal " + std::to_string(v) + " points inwards";
            return false;
        }
    }
    return true;
}

inline double
min_triangle_area(const dfx::TriangleMesh& mesh)
{
    double best = 1e300;
    for (const auto& t : mesh.triangles) {
        const Imath::V3d a(mesh.positions[t[0]]), b(mesh.positions[t[1]]), c(mesh.positions[t[2]]);
        best = std::min(best, 0.5 * (b - a).cross(c - a).length());
    }
    return best;
}

} // namespace fixtures
