// SPDX-License-Identifier: Apache-2.0
// Scenes built in code for the DropletRender tests: a camera, a plane proxy
// (PROXY layout), a SOLVE image, analytic panoramas, and closed droplet meshes
// (UV sphere, spherical cap resting on a plane) with exact normals.
#pragma once

#include <cmath>
#include <functional>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/latlong.h>
#include <dfx/mesh.h>
#include <dfx/metadata.h>

namespace dfx::testing {

using Imath::V3f;

struct TestCamera {
    int width = 64, height = 48;
    double hfov = 40, pitch = 0, roll = 0;
    Camera camera() const { return make_camera(width, height, hfov, nullptr, pitch, roll); }
};

/// PROXY image of the plane {p : n·p = n·p0}; coverage 1 where the pixel-centre ray meets it.
inline OIIO::ImageBuf
make_plane_proxy(const TestCamera& tc, const V3f& p0, const V3f& normal, bool covered = true)
{
    OIIO::ImageSpec spec(tc.width, tc.height, 7, OIIO::TypeFloat);
    spec.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    set_camera_metadata(spec, tc.hfov, tc.pitch, tc.roll);
    spec.attribute("dfx:proxy", "plane (test)");
    OIIO::ImageBuf buf(spec, OIIO::InitializePixels::Yes);
    const Camera cam = tc.camera();
    const V3f n = normal.normalized();
    for (int y = 0; y < tc.height && covered; ++y)
        for (int x = 0; x < tc.width; ++x) {
            const Imath::V3d d = cam.ray_direction(x + 0.5, y + 0.5);
            const double denom = d.x * n.x + d.y * n.y + d.z * n.z;
            const double t = (p0.x * n.x + p0.y * n.y + p0.z * n.z) / denom;
            if (!(t > 0) || std::fabs(denom) < 1e-9)
                continue;
            const float px[7]
                = { n.x, n.y, n.z, float(t * d.x), float(t * d.y), float(t * d.z), 1.0f };
            buf.setpixel(x, y, px, 7);
        }
    return buf;
}

/// SOLVE image with a per-pixel albedo (function of the pixel), k = 0.
inline OIIO::ImageBuf
make_solve(const TestCamera& tc, const std::function<V3f(int, int)>& albedo, const V3f& esun,
    const V3f& sundir, const V3f& lenv = V3f(-1))
{
    OIIO::ImageSpec spec(tc.width, tc.height, 5, OIIO::TypeFloat);
    spec.channelnames = { "albedo.R", "albedo.G", "albedo.B", "specular.k", "stroke.mask" };
    set_float_array(spec, "dfx:Esun", { esun.x, esun.y, esun.z });
    const V3f l = sundir.normalized();
    set_float_array(spec, "dfx:sundir", { l.x, l.y, l.z });
    if (lenv.x >= 0) {
        set_float_array(spec, "dfx:Lenv", { lenv.x, lenv.y, lenv.z });
        spec.attribute("dfx:Cmodel", "hemisphere");
    }
    set_camera_metadata(spec, tc.hfov, tc.pitch, tc.roll);
    OIIO::ImageBuf buf(spec, OIIO::InitializePixels::Yes);
    for (int y = 0; y < tc.height; ++y)
        for (int x = 0; x < tc.width; ++x) {
            const V3f a = albedo(x, y);
            const float px[5] = { a.x, a.y, a.z, 0.0f, 0.0f };
            buf.setpixel(x, y, px, 5);
        }
    return buf;
}

/// Lat-long panorama of an analytic radiance function of the world direction.
inline OIIO::ImageBuf
make_panorama(int width, int height, const std::function<V3f(const V3f&)>& radiance)
{
    OIIO::ImageSpec spec(width, height, 3, OIIO::TypeFloat);
    OIIO::ImageBuf buf(spec);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const Imath::V3d d = direction_from_latlong((x + 0.5) / width, (y + 0.5) / height);
            const V3f L = radiance(V3f(float(d.x), float(d.y), float(d.z)));
            const float px[3] = { L.x, L.y, L.z };
            buf.setpixel(x, y, px, 3);
        }
    return buf;
}

/// Closed UV sphere, outward counter-clockwise triangles, exact normals.
inline TriangleMesh
make_sphere(const V3f& centre, float radius, int rings = 64, int segments = 128)
{
    TriangleMesh m;
    m.name = "sphere";
    auto add = [&](const V3f& n) {
        m.positions.push_back(centre + radius * n);
        m.normals.push_back(n);
        return int(m.positions.size()) - 1;
    };
    const int north = add(V3f(0, 1, 0));
    for (int i = 1; i < rings; ++i) {
        const double theta = k_pi * i / rings;
        for (int j = 0; j < segments; ++j) {
            const double phi = 2 * k_pi * j / segments;
            add(V3f(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)),
                float(std::sin(theta) * std::sin(phi))));
        }
    }
    const int south = add(V3f(0, -1, 0));
    auto ring = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
    for (int j = 0; j < segments; ++j)
        m.triangles.push_back(Imath::V3i(north, ring(1, j + 1), ring(1, j)));
    for (int i = 1; i + 1 < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            const int a = ring(i, j), b = ring(i, j + 1), c = ring(i + 1, j),
                      d = ring(i + 1, j + 1);
            m.triangles.push_back(Imath::V3i(a, b, d));
            m.triangles.push_back(Imath::V3i(a, d, c));
        }
    for (int j = 0; j < segments; ++j)
        m.triangles.push_back(Imath::V3i(south, ring(rings - 1, j), ring(rings - 1, j + 1)));
    return m;
}

/// A resting droplet: the spherical cap of contact angle `contact_deg` and
/// base radius `base_radius` on the plane y = `plane_y`, centred above
/// (cx, cz), closed by a flat base; the base ring and base vertices are
/// contact vertices and the ring edges are creases.
inline TriangleMesh
make_cap(float cx, float cz, float plane_y, float base_radius, float contact_deg, int rings = 32,
    int segments = 96)
{
    const double theta_c = contact_deg * k_pi / 180.0;
    const double R = base_radius / std::sin(theta_c);
    const V3f centre(cx, float(plane_y - R * std::cos(theta_c)), cz);
    TriangleMesh m;
    m.name = "cap";
    auto add = [&](const V3f& p, const V3f& n) {
        m.positions.push_back(p);
        m.normals.push_back(n);
        return int(m.positions.size()) - 1;
    };
    const int apex = add(centre + float(R) * V3f(0, 1, 0), V3f(0, 1, 0));
    for (int i = 1; i <= rings; ++i) {
        const double theta = theta_c * i / rings;
        for (int j = 0; j < segments; ++j) {
            const double phi = 2 * k_pi * j / segments;
            V3f n(float(std::sin(theta) * std::cos(phi)), float(std::cos(theta)),
                float(std::sin(theta) * std::sin(phi)));
            V3f p = centre + float(R) * n;
            if (i == rings)
                p.y = plane_y;
            add(p, n);
        }
    }
    auto ring = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
    for (int j = 0; j < segments; ++j)
        m.triangles.push_back(Imath::V3i(apex, ring(1, j + 1), ring(1, j)));
    for (int i = 1; i < rings; ++i)
        for (int j = 0; j < segments; ++j) {
            const int a = ring(i, j), b = ring(i, j + 1), c = ring(i + 1, j),
                      d = ring(i + 1, j + 1);
            m.triangles.push_back(Imath::V3i(a, b, d));
            m.triangles.push_back(Imath::V3i(a, d, c));
        }
    // Flat base: concentric rings down to a centre vertex, normals −Y.
    const int base_rings = 8;
    std::vector<int> previous(segments);
    for (int j = 0; j < segments; ++j) {
        previous[j] = ring(rings, j);
        m.contact_vertices.push_back(previous[j]);
        m.crease_edges.push_back(Imath::V2i(ring(rings, j), ring(rings, j + 1)));
    }
    for (int k = 1; k < base_rings; ++k) {
        const float r = base_radius * float(base_rings - k) / base_rings;
        std::vector<int> current(segments);
        for (int j = 0; j < segments; ++j) {
            const double phi = 2 * k_pi * j / segments;
            current[j]
                = add(V3f(cx + r * float(std::cos(phi)), plane_y, cz + r * float(std::sin(phi))),
                    V3f(0, -1, 0));
            m.contact_vertices.push_back(current[j]);
        }
        for (int j = 0; j < segments; ++j) {
            const int a = previous[j], b = previous[(j + 1) % segments], c = current[j],
                      d = current[(j + 1) % segments];
            m.triangles.push_back(Imath::V3i(a, d, c));
            m.triangles.push_back(Imath::V3i(a, b, d));
        }
        previous = current;
    }
    const int centre_base = add(V3f(cx, plane_y, cz), V3f(0, -1, 0));
    m.contact_vertices.push_back(centre_base);
    for (int j = 0; j < segments; ++j)
        m.triangles.push_back(Imath::V3i(previous[j], previous[(j + 1) % segments], centre_base));
    return m;
}

/// A flat water layer: the closed box [x0, x1] × [plane_y, plane_y + depth] ×
/// [z0, z1] with outward counter-clockwise faces and flat normals (four
/// vertices per face); its bottom face lies on the plane y = plane_y and is the
/// droplet's base (contact vertices), the rest is the water–air surface.
inline TriangleMesh
make_slab(float x0, float x1, float z0, float z1, float plane_y, float depth)
{
    TriangleMesh m;
    m.name = "slab";
    const float y0 = plane_y, y1 = plane_y + depth;
    auto face = [&](V3f a, V3f b, V3f c, V3f d, V3f n, bool base) {
        // a, b, c, d counter-clockwise seen from outside (along −n)
        const int first = int(m.positions.size());
        for (const V3f& p : { a, b, c, d }) {
            m.positions.push_back(p);
            m.normals.push_back(n);
            if (base)
                m.contact_vertices.push_back(int(m.positions.size()) - 1);
        }
        m.triangles.push_back(Imath::V3i(first, first + 1, first + 2));
        m.triangles.push_back(Imath::V3i(first, first + 2, first + 3));
    };
    face(V3f(x0, y1, z0), V3f(x0, y1, z1), V3f(x1, y1, z1), V3f(x1, y1, z0), V3f(0, 1, 0), false);
    face(V3f(x0, y0, z0), V3f(x1, y0, z0), V3f(x1, y0, z1), V3f(x0, y0, z1), V3f(0, -1, 0), true);
    face(V3f(x0, y0, z1), V3f(x1, y0, z1), V3f(x1, y1, z1), V3f(x0, y1, z1), V3f(0, 0, 1), false);
    face(V3f(x0, y0, z0), V3f(x0, y1, z0), V3f(x1, y1, z0), V3f(x1, y0, z0), V3f(0, 0, -1), false);
    face(V3f(x1, y0, z0), V3f(x1, y1, z0), V3f(x1, y1, z1), V3f(x1, y0, z1), V3f(1, 0, 0), false);
    face(V3f(x0, y0, z0), V3f(x0, y0, z1), V3f(x0, y1, z1), V3f(x0, y1, z0), V3f(-1, 0, 0), false);
    return m;
}

} // namespace dfx::testing
