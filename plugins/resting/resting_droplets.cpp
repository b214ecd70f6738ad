// SPDX-License-Identifier: Apache-2.0
#include "resting_droplets.h"

#include <OpenImageIO/strutil.h>

namespace dfx {

using OIIO::Strutil::fmt::format;

bool
resting_droplets(RestingResult& out, const OIIO::ImageBuf& proxy_image,
    const OIIO::ImageBuf& heightfield, const RestingSettings& settings, OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(
            out, roi, "RestingDroplets: a ROI is not supported (droplets are meshed whole)"))
        return false;
    ProxySurface proxy;
    std::string why;
    if (!proxy.init(proxy_image, &why)) {
        out.error("input 'proxy': " + why);
        return false;
    }
    if (!build_resting_meshes(out, proxy, heightfield, settings, nthreads)) {
        out.error("input 'heightfield': " + out.geterror());
        return false;
    }
    proxy.to_scene(out.meshes); // the scene's world when the proxy has a camera pose
    size_t triangles = 0;
    double volume = 0;
    for (const TriangleMesh& m : out.meshes) {
        triangles += m.triangles.size();
        volume += signed_volume(m);
    }
    out.infofmt("{} droplet meshes, {} triangles, volume {:.4g} m^3 (height-field integral "
                "{:.4g} m^3; height rescale furthest from 1: {:.4f})",
        out.meshes.size(), triangles, volume, out.report.height_integral,
        out.report.worst_volume_factor);
    return true;
}

RestingResult
resting_droplets(const OIIO::ImageBuf& proxy_image, const OIIO::ImageBuf& heightfield,
    const RestingSettings& settings, OIIO::ROI roi, int nthreads)
{
    RestingResult out;
    if (!resting_droplets(out, proxy_image, heightfield, settings, roi, nthreads)
        && !out.has_error())
        out.error("RestingDroplets: failed");
    return out;
}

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
        d.params = resting_params().declarations();
        return d;
    }();
    return d;
}

bool
RestingDropletsOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    RestingSettings settings;
    if (!resting_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    RestingResult result
        = resting_droplets(*inputs[1].image, *inputs[2].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { append_meshes(inputs[0], std::move(result.meshes), "--resting") };
    return true;
}

} // namespace dfx
