// SPDX-License-Identifier: Apache-2.0
#include "hanging_mesh.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/strutil.h>

#include <dfx/constants.h>

namespace dfx {

namespace {

// The side of both models: n rings of m vertices (level i, slice j at index
// (i − 1)·m + j, level 1 at the top) joined by quads, level n fanned to the
// apex at index m·n.
void
add_side_triangles(TriangleMesh& mesh, int m, int n)
{
    auto vid = [&](int i, int j) { return (i - 1) * m + (j % m); };
    for (int i = 1; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            mesh.triangles.emplace_back(vid(i, j), vid(i + 1, j), vid(i + 1, j + 1));
            mesh.triangles.emplace_back(vid(i, j), vid(i + 1, j + 1), vid(i, j + 1));
        }
    for (int j = 0; j < m; ++j)
        mesh.triangles.emplace_back(vid(n, j), m * n, vid(n, j + 1));
}

} // namespace

double
hanging_level_radius(double r, double alpha, double epsilon)
{
    const double c = std::cos(alpha);
    const double w = 1.0 + (epsilon - 1.0) * c; // elongation weight w_i
    return w * std::abs((r / k_pi) * std::asin(std::clamp(2.0 * c - 1.0, -1.0, 1.0)) - 0.5 * r);
}

bool
build_hanging_mesh(const Imath::V3d& attach, double r, double epsilon, int slices, int levels,
    TriangleMesh& mesh, std::string* why)
{
    if (!(epsilon >= 1.0 && epsilon <= 2.0)) {
        if (why)
            *why = OIIO::Strutil::fmt::format("epsilon = {} is outside [1, 2]", epsilon);
        return false;
    }
    if (slices < 3 || levels < 1 || !(r > 0.0) || !std::isfinite(r)) {
        if (why)
            *why = OIIO::Strutil::fmt::format(
                "needs m >= 3 slices, n >= 1 levels and a positive radius (m = {}, n = {}, r = {})",
                slices, levels, r);
        return false;
    }
    const int m = slices, n = levels;
    mesh = TriangleMesh();
    mesh.positions.reserve(size_t(m) * n + 1);
    // Level i = 1..n at α_i = (π/2)(n − i + 1)/n: depth r·cos α_i below the
    // ring along gravity (world −Y), radius r_i (docs/design.md §8.3).
    for (int i = 1; i <= n; ++i) {
        const double alpha = 0.5 * k_pi * double(n - i + 1) / double(n);
        const double depth = r * std::cos(alpha);
        const double radius = hanging_level_radius(r, alpha, epsilon);
        for (int j = 0; j < m; ++j) {
            const double beta = 2.0 * k_pi * j / m;
            mesh.positions.emplace_back(
                attach + Imath::V3d(radius * std::cos(beta), -depth, radius * std::sin(beta)));
        }
    }
    mesh.positions.emplace_back(attach + Imath::V3d(0, -r, 0)); // apex (α = 0)
    auto vid = [&](int i, int j) { return (i - 1) * m + (j % m); };
    add_side_triangles(mesh, m, n);
    // Flat cap at the ring: a zig-zag strip (no centre vertex, so m·n + 1 vertices).
    int lo = 0, hi = m - 1;
    bool left = true;
    while (hi - lo >= 2) {
        if (left)
            mesh.triangles.emplace_back(vid(1, lo), vid(1, lo + 1), vid(1, hi)), ++lo;
        else
            mesh.triangles.emplace_back(vid(1, lo), vid(1, hi - 1), vid(1, hi)), --hi;
        left = !left;
    }
    if (signed_volume(mesh) < 0.0)
        for (Imath::V3i& t : mesh.triangles)
            std::swap(t[1], t[2]);
    for (int j = 0; j < m; ++j) {
        mesh.contact_vertices.push_back(vid(1, j));
        mesh.crease_edges.emplace_back(vid(1, j), vid(1, j + 1));
    }
    // Normals: the side from its faces; ring vertices from the side faces only
    // (the cap is the attachment, not averaged across the crease).
    const size_t cap_begin = size_t(m) * (2 * n - 1); // side + apex triangles come first
    const std::vector<Imath::V3d> sum = area_weighted_normal_sums(mesh, 0, cap_begin);
    mesh.normals.resize(mesh.positions.size());
    for (size_t v = 0; v < sum.size(); ++v)
        mesh.normals[v]
            = sum[v].length() > 0 ? Imath::V3f(sum[v].normalized()) : Imath::V3f(0, 1, 0);
    return true;
}

} // namespace dfx

namespace dfx {

namespace {

// build_attached_hanging_mesh's steps, in its order.

// Slice j of the drop (horizontal direction `dir` from the apex): the profile
// as a polyline of (x, z) from the apex, cut where it meets the solid
// (bisection on the crossing segment), or extended straight up to the solid
// when it ends below it (*extended: the largest such extension so far).
bool
hanging_slice(const Imath::V3d& apex, const Imath::V3d& dir, int j,
    const std::vector<PendantPoint>& profile, const SurfaceHeight& surface,
    std::vector<Imath::V2d>& out, double* extended, std::string* why)
{
    using OIIO::Strutil::fmt::format;
    auto fail = [&](const std::string& text) {
        if (why)
            *why = text;
        return false;
    };
    auto at = [&](double x, double z) { return apex + x * dir + Imath::V3d(0, z, 0); };
    // g = height above the solid; < 0 below it.
    auto gap = [&](const Imath::V3d& p, double& g) {
        double y;
        if (!surface(p.x, p.z, y))
            return false;
        g = p.y - y;
        return true;
    };
    // The slice as a polyline of (x, z) from the apex, cut at the solid.
    std::vector<Imath::V2d> line { { 0, 0 } };
    bool cut = false;
    for (size_t k = 1; k < profile.size() && !cut; ++k) {
        const Imath::V2d a(profile[k - 1].x, profile[k - 1].z), b(profile[k].x, profile[k].z);
        double gb;
        if (!gap(at(b.x, b.y), gb))
            return fail(format("no solid above the drop's slice {} (cannot hang)", j));
        if (gb < 0) {
            line.push_back(b);
            continue;
        }
        // Bisection on the segment for the crossing (g(a) < 0 ≤ g(b)).
        double lo = 0, hi = 1;
        for (int it = 0; it < 60; ++it) {
            const double mid = 0.5 * (lo + hi);
            const Imath::V2d q = a + mid * (b - a);
            double gq;
            if (!gap(at(q.x, q.y), gq))
                return fail(format("no solid above the drop's slice {} (cannot hang)", j));
            (gq < 0 ? lo : hi) = mid;
        }
        line.push_back(a + hi * (b - a));
        cut = true;
    }
    if (!cut) {
        // The profile ends below the solid: straight up to it.
        const Imath::V2d last = line.back();
        double g;
        if (!gap(at(last.x, last.y), g))
            return fail(format("no solid above the drop's slice {} (cannot hang)", j));
        if (-g > 0)
            line.emplace_back(last.x, last.y - g);
        if (extended)
            *extended = std::max(*extended, -g);
    }
    out = std::move(line);
    return true;
}

// The side vertices, levels i = 1..n of the m slices (`lines`, from the apex),
// into mesh.positions[(i − 1)·m + j]; ring[j] is slice j's contact point.
// The lowest n_low share one arc-length distribution, up to 0.9 of
// the shortest slice (so they are horizontal circles about the axis: the
// drop hangs along −Y whatever the solid's tilt); the n − n_low above are
// uniform per slice from there to its contact point (level 1).
void
place_hanging_levels(const std::vector<std::vector<Imath::V2d>>& lines, const Imath::V3d& apex,
    int m, int n, TriangleMesh& mesh, std::vector<Imath::V3d>& ring)
{
    std::vector<std::vector<double>> lens(static_cast<size_t>(m));
    double shortest = 1e300, longest = 0;
    for (int j = 0; j < m; ++j) {
        const std::vector<Imath::V2d>& line = lines[size_t(j)];
        std::vector<double>& len = lens[size_t(j)];
        len.assign(line.size(), 0.0);
        for (size_t k = 1; k < line.size(); ++k)
            len[k] = len[k - 1] + (line[k] - line[k - 1]).length();
        shortest = std::min(shortest, len.back());
        longest = std::max(longest, len.back());
    }
    const double common = 0.9 * shortest;
    const int n_low = n == 1 ? 0 : std::clamp(int(std::lround(n * common / longest)), 1, n - 1);
    for (int j = 0; j < m; ++j) {
        const double beta = 2.0 * k_pi * j / m;
        const Imath::V3d dir(std::cos(beta), 0, std::sin(beta));
        const std::vector<Imath::V2d>& line = lines[size_t(j)];
        const std::vector<double>& len = lens[size_t(j)];
        for (int i = 1; i <= n; ++i) {
            const int from_apex = n - i + 1; // 1 nearest the apex … n at the contact
            const double target = from_apex <= n_low
                ? common * from_apex / n_low
                : common + (len.back() - common) * (from_apex - n_low) / double(n - n_low);
            size_t k = 1;
            while (k + 1 < line.size() && len[k] < target)
                ++k;
            const double seg = len[k] - len[k - 1];
            const double t = seg > 0 ? std::clamp((target - len[k - 1]) / seg, 0.0, 1.0) : 1.0;
            const Imath::V2d q = line[k - 1] + t * (line[k] - line[k - 1]);
            mesh.positions[size_t((i - 1) * m + j)]
                = Imath::V3f(apex + q.x * dir + Imath::V3d(0, q.y, 0));
        }
        ring[size_t(j)] = Imath::V3d(mesh.positions[size_t(j)]);
    }
}

} // namespace

bool
build_attached_hanging_mesh(const Imath::V3d& top, const std::vector<PendantPoint>& profile,
    double top_height, const SurfaceHeight& surface, int slices, int levels, int cap_rings,
    TriangleMesh& mesh, double* extended, std::string* why)
{
    using OIIO::Strutil::fmt::format;
    auto fail = [&](const std::string& text) {
        if (why)
            *why = text;
        return false;
    };
    if (slices < 3 || levels < 1 || cap_rings < 1 || profile.size() < 2)
        return fail(format("needs m >= 3, n >= 1, cap rings >= 1 and a profile (m = {}, n = {}, "
                           "cap rings = {}, {} profile points)",
            slices, levels, cap_rings, profile.size()));
    const int m = slices, n = levels, K = cap_rings;
    const Imath::V3d apex = top - Imath::V3d(0, top_height, 0);
    if (extended)
        *extended = 0;
    mesh = TriangleMesh();
    mesh.positions.resize(size_t(m) * n + 1 + size_t(m) * (K - 1) + 1);
    std::vector<Imath::V3d> ring(static_cast<size_t>(m));
    std::vector<std::vector<Imath::V2d>> lines(static_cast<size_t>(m));
    for (int j = 0; j < m; ++j) {
        const double beta = 2.0 * k_pi * j / m;
        const Imath::V3d dir(std::cos(beta), 0, std::sin(beta));
        if (!hanging_slice(apex, dir, j, profile, surface, lines[size_t(j)], extended, why))
            return false;
    }
    place_hanging_levels(lines, apex, m, n, mesh, ring);
    const int apex_id = m * n;
    mesh.positions[size_t(apex_id)] = Imath::V3f(apex);
    // Wetted patch: inner rings k = 1..K−1 at t = 1 − k/K of the contact
    // ring's horizontal offset, on the solid; centre vertex = top.
    auto cap_id
        = [&](int k, int j) { return k == 0 ? (j % m) : apex_id + 1 + (k - 1) * m + (j % m); };
    const int centre_id = apex_id + 1 + (K - 1) * m;
    for (int k = 1; k < K; ++k)
        for (int j = 0; j < m; ++j) {
            const double t = 1.0 - double(k) / K;
            Imath::V3d q = top + t * (ring[size_t(j)] - top);
            double y;
            if (!surface(q.x, q.z, y))
                return fail("no solid above the drop's wetted patch (cannot hang)");
            q.y = y;
            mesh.positions[size_t(cap_id(k, j))] = Imath::V3f(q);
        }
    {
        Imath::V3d q = top;
        double y;
        if (surface(q.x, q.z, y))
            q.y = y;
        mesh.positions[size_t(centre_id)] = Imath::V3f(q);
    }
    auto vid = [&](int i, int j) { return (i - 1) * m + (j % m); };
    add_side_triangles(mesh, m, n);
    const size_t cap_begin = mesh.triangles.size();
    for (int k = 1; k < K; ++k)
        for (int j = 0; j < m; ++j) {
            mesh.triangles.emplace_back(cap_id(k - 1, j), cap_id(k - 1, j + 1), cap_id(k, j + 1));
            mesh.triangles.emplace_back(cap_id(k - 1, j), cap_id(k, j + 1), cap_id(k, j));
        }
    for (int j = 0; j < m; ++j)
        mesh.triangles.emplace_back(cap_id(K - 1, j), cap_id(K - 1, j + 1), centre_id);
    if (signed_volume(mesh) < 0.0)
        for (Imath::V3i& t : mesh.triangles)
            std::swap(t[1], t[2]);
    for (int j = 0; j < m; ++j) {
        mesh.contact_vertices.push_back(vid(1, j));
        mesh.crease_edges.emplace_back(vid(1, j), vid(1, j + 1));
    }
    for (int v = apex_id + 1; v <= centre_id; ++v)
        mesh.contact_vertices.push_back(v);
    // Normals: the free surface (ring included) from the side faces, the
    // patch from its faces (the crease is not averaged across).
    const std::vector<Imath::V3d> side = area_weighted_normal_sums(mesh, 0, cap_begin);
    const std::vector<Imath::V3d> patch
        = area_weighted_normal_sums(mesh, cap_begin, mesh.triangles.size());
    mesh.normals.resize(mesh.positions.size());
    for (size_t v = 0; v < side.size(); ++v) {
        const Imath::V3d s = int(v) > apex_id ? patch[v] : side[v];
        mesh.normals[v] = s.length() > 0 ? Imath::V3f(s.normalized()) : Imath::V3f(0, 1, 0);
    }
    return true;
}

} // namespace dfx
