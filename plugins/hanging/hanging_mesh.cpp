// SPDX-License-Identifier: Apache-2.0
#include "hanging_mesh.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/strutil.h>

#include <dfx/constants.h>

namespace dfx {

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
    const int apex = m * n;
    for (int i = 1; i < n; ++i)
        for (int j = 0; j < m; ++j) {
            mesh.triangles.emplace_back(vid(i, j), vid(i + 1, j), vid(i + 1, j + 1));
            mesh.triangles.emplace_back(vid(i, j), vid(i + 1, j + 1), vid(i, j + 1));
        }
    for (int j = 0; j < m; ++j)
        mesh.triangles.emplace_back(vid(n, j), apex, vid(n, j + 1));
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
