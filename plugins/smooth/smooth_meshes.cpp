// SPDX-License-Identifier: Apache-2.0
#include "smooth_meshes.h"

#include <atomic>
#include <cmath>

#include <tbb/parallel_for.h>

#include <dfx/parallel.h>

#include <OpenImageIO/strutil.h>

namespace dfx {

using OIIO::Strutil::fmt::format;

const ParamTable<SmoothSettings>&
smooth_params()
{
    using S = SmoothSettings;
    using Scheme = SubdivisionScheme;
    static const auto table
        = ParamTable<S>()
              .add("level", &S::level, "refinement levels (each x4 triangles)", 0, 5)
              .add("scheme", &S::scheme,
                  { { "auto", Scheme::Loop }, { "loop", Scheme::Loop },
                      { "catmark", Scheme::CatmullClark } },
                  "auto (= loop for triangles), loop or catmark")
              .add("max_triangles", &S::max_triangles,
                  "refuse to produce more triangles than this (memory bound)", 1000, 1e10);
    return table;
}

bool
smooth_meshes(SmoothResult& result, const MeshList& in, const SmoothSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(result, roi, "SmoothMeshes: meshes have no ROI"))
        return false;
    const int level = settings.level;
    const SubdivisionScheme scheme = settings.scheme;
    const size_t max_triangles = size_t(settings.max_triangles);
    SmoothReport& report = result.report;
    report = SmoothReport();
    MeshList& out = result.meshes;
    for (const TriangleMesh& m : in)
        report.triangles_before += m.triangles.size();
    // Loop: ×4 per level; Catmull–Clark on triangles: ×3 then ×4, ×2 when split.
    const double growth
        = scheme == SubdivisionScheme::Loop ? std::pow(4.0, level) : 6.0 * std::pow(4.0, level - 1);
    if (level > 0 && double(report.triangles_before) * growth > double(max_triangles)) {
        result.errorfmt("{} triangles at level {} would give about {:.0f} triangles, above the "
                        "limit of {}; use a lower level",
            report.triangles_before, level, double(report.triangles_before) * growth,
            max_triangles);
        return false;
    }
    out.assign(in.size(), TriangleMesh());
    std::vector<std::string> errors(in.size());
    std::atomic<bool> ok { true };
    auto work = [&] {
        tbb::parallel_for(size_t(0), in.size(), [&](size_t k) {
            if (!subdivide_mesh(in[k], level, scheme, out[k], &errors[k]))
                ok = false;
        });
    };
    run_with_threads(nthreads, work);
    if (!ok) {
        for (size_t k = 0; k < in.size(); ++k)
            if (!errors[k].empty()) {
                result.errorfmt("mesh {} ('{}'): {}", k, in[k].name, errors[k]);
                break;
            }
        return false;
    }
    for (size_t k = 0; k < in.size(); ++k) {
        const double before = signed_volume(in[k]), after = signed_volume(out[k]);
        report.volume_before += before;
        report.volume_after += after;
        report.triangles_after += out[k].triangles.size();
        if (before != 0.0)
            report.worst_relative_change = std::max(
                report.worst_relative_change, std::abs(after - before) / std::abs(before));
    }
    const double change = report.volume_before != 0.0
        ? 100.0 * (report.volume_after - report.volume_before) / report.volume_before
        : 0.0;
    result.infofmt("level {} {}: {} meshes, {} -> {} triangles, volume change {:+.2f} % "
                   "(worst single mesh {:.2f} %)",
        level, scheme == SubdivisionScheme::Loop ? "Loop" : "Catmull-Clark", out.size(),
        report.triangles_before, report.triangles_after, change,
        100.0 * report.worst_relative_change);
    return true;
}

SmoothResult
smooth_meshes(const MeshList& in, const SmoothSettings& settings, OIIO::ROI roi, int nthreads)
{
    SmoothResult result;
    if (!smooth_meshes(result, in, settings, roi, nthreads) && !result.has_error())
        result.error("SmoothMeshes: failed");
    return result;
}

const OpDecl&
SmoothMeshesOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "SmoothMeshes";
        d.verb = "smooth";
        d.help = "OpenSubdiv smoothing of droplet meshes (contact line creased, limit normals)";
        d.description
            = "Uniform OpenSubdiv (Far) refinement of every mesh: Loop for triangle meshes\n"
              "(scheme=auto|loop), Catmull-Clark on request (scheme=catmark; triangles become\n"
              "quads at level 1, the output is re-triangulated). Crease edges (the contact line)\n"
              "are infinitely sharp, so the contact line stays a curve on the base and a flat "
              "base\n"
              "stays flat. Output: limit positions, limit normals (contact vertices take the\n"
              "visible side of the crease). The volume change is reported (-v).\n"
              "Stack: meshes --smooth  (pops a mesh list, pushes the smoothed list).\n"
              "level=0 passes the input through unchanged.";
        d.inputs = { { "meshes", PortKind::Mesh, "mesh list" } };
        d.outputs = { { "meshes", PortKind::Mesh, "smoothed mesh list" } };
        d.params = smooth_params().declarations();
        return d;
    }();
    return d;
}

bool
SmoothMeshesOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    SmoothSettings settings;
    if (!smooth_params().parse(params, settings, ctx))
        return false;
    if (settings.level == 0 || inputs[0].meshes->empty()) {
        outputs = { inputs[0] }; // identity
        return true;
    }
    SmoothResult result = smooth_meshes(*inputs[0].meshes, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx, "input 'meshes' ('" + inputs[0].source + "'): "))
        return false;
    ctx.report_progress(1.0);
    outputs = { Item::mesh(std::move(result.meshes), "--smooth") };
    return true;
}

} // namespace dfx
