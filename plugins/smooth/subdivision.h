// SPDX-License-Identifier: Apache-2.0
// Droplet smoothing with OpenSubdiv 3.5 (Far): uniform refinement, the
// contact line kept as an infinitely sharp crease, limit positions and limit
// normals (docs/design.md §8.4).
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
/// for a non-manifold mesh (check_manifold) or when OpenSubdiv rejects the
/// topology.
/// True when no edge is shared by more than two triangles (what OpenSubdiv's
/// refinement needs); else false with `why` naming the first such edge.
bool check_manifold(const TriangleMesh& mesh, std::string* why = nullptr);

bool subdivide_mesh(const TriangleMesh& in, int level, SubdivisionScheme scheme, TriangleMesh& out,
    std::string* error);

} // namespace dfx
