// SPDX-License-Identifier: Apache-2.0
// Droplet smoothing with OpenSubdiv 3.5 (Far): uniform refinement, the
// contact line kept as an infinitely sharp crease, limit positions and limit
// normals (DESIGN.md §3 "Smoothing").
#pragma once

#include <string>

#include <dfx/mesh.h>

namespace dfx {

enum class SubdivisionScheme {
    Loop, ///< triangles (our meshes): C² limit surface away from extraordinary vertices
    CatmullClark ///< quads; triangles are split into quads at level 1, output re-triangulated
};

/// Refine `in` `level` times (0 = copy). Crease edges of `in` become
/// infinitely sharp, so the contact line stays a curve of contact vertices and
/// a flat base stays flat. Output: limit positions; normals = limit normals
/// (T1 × T2) except on contact vertices, which take the area-weighted normal of
/// their non-contact faces (the visible side of the crease); the refined
/// contact vertices and crease edges are carried over. False (with `error`)
/// when OpenSubdiv rejects the topology (e.g. a non-manifold mesh).
bool subdivide_mesh(const TriangleMesh& in, int level, SubdivisionScheme scheme, TriangleMesh& out,
    std::string* error);

} // namespace dfx
