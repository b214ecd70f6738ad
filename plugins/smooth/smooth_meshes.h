// SPDX-License-Identifier: Apache-2.0
// SmoothMeshes (`--smooth`): OpenSubdiv refinement of every mesh of a mesh
// list (Loop for triangles, Catmull–Clark on request), the contact line
// creased, limit positions and normals (dfx::subdivide_mesh, subdivision.h).
#pragma once

#include <dfx/mesh.h>
#include <dfx/operator.h>

#include "subdivision.h"

namespace dfx {

struct SmoothReport {
    size_t triangles_before = 0, triangles_after = 0;
    double volume_before = 0, volume_after = 0; ///< sums, m³
    double worst_relative_change = 0; ///< largest |ΔV/V| of one mesh
};

/// Working form: smooth every mesh of `in` into `out` (same order). Fails
/// when the refined list would exceed `max_triangles` or OpenSubdiv rejects a mesh.
bool smooth_meshes(const MeshList& in, int level, SubdivisionScheme scheme, MeshList& out,
    SmoothReport* report, std::string* error, size_t max_triangles = 50000000, int nthreads = 0);

class SmoothMeshesOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
