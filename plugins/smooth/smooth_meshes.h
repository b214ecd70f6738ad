// SPDX-License-Identifier: Apache-2.0
// SmoothMeshes (`--smooth`, docs/design.md §8.4): OpenSubdiv refinement of every
// mesh of a mesh list (Loop for triangles, Catmull–Clark on request), the
// contact line creased, limit positions and normals (subdivide_mesh,
// subdivision.h).
#pragma once

#include <dfx/mesh.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

#include "subdivision.h"

namespace dfx {

/// The parameters of SmoothMeshes (smooth_params() binds them).
struct SmoothSettings {
    int level = 2; ///< refinement levels (each ×4 triangles); 0 = pass through
    SubdivisionScheme scheme = SubdivisionScheme::Loop; ///< "auto" = loop for triangles
    double max_triangles = 50000000; ///< refuse to produce more (memory bound)
};
const ParamTable<SmoothSettings>& smooth_params();

struct SmoothReport {
    size_t triangles_before = 0, triangles_after = 0;
    double volume_before = 0, volume_after = 0; ///< sums, m³
    double worst_relative_change = 0; ///< largest |ΔV/V| of one mesh
};

struct SmoothResult : MeshResult {
    SmoothReport report;
};

/// Working form: every mesh of `in` smoothed into out.meshes (same order).
/// Fails when the refined list would exceed settings.max_triangles or
/// OpenSubdiv rejects a mesh (naming it). Meshes have no ROI: a defined one
/// is an error.
bool smooth_meshes(SmoothResult& out, const MeshList& in, const SmoothSettings& settings = {},
    OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
SmoothResult smooth_meshes(
    const MeshList& in, const SmoothSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class SmoothMeshesOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
