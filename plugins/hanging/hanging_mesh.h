// SPDX-License-Identifier: Apache-2.0
// The hanging-droplet model (paper §5.1, docs/design.md §8.3): a raised-cosine
// bell of m slices and n levels hanging under its attachment ring. World
// frame, metres, +Y up (docs/design.md §1).
#pragma once

#include <string>

#include <Imath/ImathVec.h>

#include <dfx/mesh.h>

namespace dfx {

/// docs/design.md §8.3: r_i = w_i·|(r/π)·asin(2 cos α − 1) − r/2|, w_i = 1 + (ε − 1) cos α,
/// α the polar angle from the apex (α = π/2 at the attachment ring).
double hanging_level_radius(double r, double alpha, double epsilon);

/// The model in world units: attachment centre `attach`, ring radius r
/// (metres), ring perpendicular to gravity (world −Y), apex at depth r below
/// the ring. m·n + 1 vertices: n rings of m (level i at α_i = (π/2)(n−i+1)/n,
/// depth r·cos α_i, radius r_i) and the apex; closed at the ring by a flat cap
/// (no extra vertex). Contact vertices = the ring; crease edges = the ring.
/// False (with `why`) for ε outside [1, 2], m < 3 or n < 1.
bool build_hanging_mesh(const Imath::V3d& attach, double r, double epsilon, int slices, int levels,
    TriangleMesh& mesh, std::string* why);

} // namespace dfx
