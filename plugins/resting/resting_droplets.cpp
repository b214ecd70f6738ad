// SPDX-License-Identifier: Apache-2.0
#include "resting_droplets.h"

#include <OpenImageIO/strutil.h>

namespace dfx {

using OIIO::Strutil::fmt::format;

const OpDecl&
RestingDropletsOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "RestingDroplets";
        d.verb = "resting";
        d.help = "Height field + proxy -> one closed droplet mesh per stroke component";
        d.description
            = "For each label of the height field: a top surface over grid nodes every `cell`\n"
              "pixels (auto: about cells_per_radius cells across the droplet's half-width\n"
              "d_max = peak height / dfx:heightfield_aspect), a marching-squares contact line at "
              "sub-pixel precision (zero crossing,\n"
              "by bisection, of the droplet mask blurred by contour_sigma, minus 0.5) and a base\n"
              "sharing the contour. The base follows the proxy (ray through the pixel position\n"
              "intersected with the tangent planes of the neighbouring proxy pixels, blended\n"
              "bilinearly); the height (pixels) runs along the proxy normal and is scaled by the\n"
              "pixel footprint at the droplet's mean depth (camera.h pixel_footprint). Meshes are\n"
              "closed, outward, in world metres; contact line = crease edges, contact vertices =\n"
              "contour + base.\n"
              "Stack: [meshes] proxy heightfield --resting  (pushes a mesh list; an optional mesh\n"
              "list below the two images is appended to).\n"
              "Droplets with a pixel of proxy coverage < min_coverage are skipped with a warning.\n"
              "Memory: each droplet's cage stays under max_vertices vertices (cell enlarged).";
        d.inputs = { { "meshes", PortKind::Mesh, "mesh list to append to", true },
            { "proxy", PortKind::Data, "PROXY image (N, P, A + camera metadata)" },
            { "heightfield", PortKind::Data, "height field (height,label) from --heightfield" } };
        d.outputs = { { "meshes", PortKind::Mesh, "input meshes + one mesh per droplet" } };
        d.params = {
            { "cell", ParamType::Int, "0", "cage grid step in pixels (0 = auto)", 0, 256 },
            { "cells_per_radius", ParamType::Float, "8",
                "auto cell: cells across the droplet's half-width d_max (= peak height / aspect)",
                1, 200 },
            { "max_vertices", ParamType::Int, "20000",
                "per droplet; the cell grows to stay below (memory bound)", 64, 1e8 },
            { "min_coverage", ParamType::Float, "0.5",
                "proxy coverage required under every droplet pixel", 0.0, 1.0 },
            { "contour_sigma", ParamType::Float, "0.7",
                "blur (pixels) of the mask that places the sub-pixel contact line", 0.0, 10.0 },
            { "preserve_volume", ParamType::Bool, "1",
                "rescale each droplet's heights so its volume equals the height-field integral", 0,
                1 },
            { "lift", ParamType::Float, "0",
                "offset of the droplet along the proxy normal, in pixels", -10.0, 10.0 },
        };
        return d;
    }();
    return d;
}

bool
RestingDropletsOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ProxySurface proxy;
    std::string why;
    if (!proxy.init(*inputs[1].image, &why))
        return ctx.fail("input 'proxy' ('" + inputs[1].source + "'): " + why);
    RestingMeshOptions options;
    options.cell = params.get_int("cell");
    options.cells_per_radius = params.get_float("cells_per_radius");
    options.max_vertices = params.get_int("max_vertices");
    options.min_coverage = params.get_float("min_coverage");
    options.contour_sigma = params.get_float("contour_sigma");
    options.lift = params.get_float("lift");
    options.preserve_volume = params.get_bool("preserve_volume");
    options.progress = [&ctx](double f) { ctx.report_progress(f); };
    MeshList created;
    RestingMeshReport report;
    if (!build_resting_meshes(
            *inputs[2].image, proxy, options, created, &report, &why, ctx.nthreads))
        return ctx.fail("input 'heightfield' ('" + inputs[2].source + "'): " + why);
    if (report.off_proxy > 0) {
        std::string list;
        for (size_t k = 0; k < report.skipped_labels.size() && k < 12; ++k)
            list += (k ? ", " : "") + std::to_string(report.skipped_labels[k]);
        ctx.warn(format("{} droplet(s) lie (partly) outside the proxy (coverage < {}): skipped "
                        "(labels {}{})",
            report.off_proxy, options.min_coverage, list,
            report.skipped_labels.size() > 12 ? ", ..." : ""));
    }
    if (report.coarsened > 0)
        ctx.warn(format("{} droplet(s) would exceed max_vertices={}: their cage grid was "
                        "coarsened to keep memory bounded",
            report.coarsened, options.max_vertices));
    size_t triangles = 0;
    double volume = 0;
    for (const TriangleMesh& m : created) {
        triangles += m.triangles.size();
        volume += signed_volume(m);
    }
    ctx.info(format("{} droplet meshes, {} triangles, volume {:.4g} m^3 (height-field integral "
                    "{:.4g} m^3; height rescale furthest from 1: {:.4f})",
        created.size(), triangles, volume, report.height_integral, report.worst_volume_factor));
    const bool have_input = inputs[0].meshes != nullptr;
    if (created.empty() && have_input) {
        outputs = { inputs[0] }; // identity: nothing to add
        return true;
    }
    MeshList all = have_input ? *inputs[0].meshes : MeshList();
    for (TriangleMesh& m : created)
        all.push_back(std::move(m));
    outputs = { Item::mesh(std::move(all), "--resting") };
    return true;
}

} // namespace dfx
