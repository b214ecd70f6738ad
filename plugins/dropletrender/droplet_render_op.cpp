// SPDX-License-Identifier: Apache-2.0
// The DropletRender operator: declaration (parameters, stack order) and run().
#include <cstdio>

#include <dfx/image_io.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>
#include <dfx/tiles.h>

#include "droplet_render.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace dfx {

namespace {

std::string
fmt3(const double v[3])
{
    char buf[96];
    std::snprintf(buf, sizeof buf, "(%.4g, %.4g, %.4g)", v[0], v[1], v[2]);
    return buf;
}

} // namespace

const ParamTable<DropletRenderSettings>&
dropletrender_params()
{
    using S = DropletRenderSettings;
    static const auto table
        = ParamTable<S>()
              .add("spp", &S::spp,
                  "camera samples per pixel (stratified sx*sy, sx = round(sqrt(spp)))", 1, 65536)
              .add("adaptive", &S::adaptive,
                  "adaptive sampling: a pixel whose first spp/4 samples (one per 2x2 strata) and "
                  "four corners agree within this relative spread keeps them (0: every pixel takes "
                  "spp)",
                  0, 1)
              .add("seed", &S::seed,
                  "random seed (results are bit-identical for any thread count); under --frames or "
                  "--manifest each frame hashes it with its number unless seed= is given",
                  0, 2147483647)
              .add("depth", &S::depth, "maximum interactions per path (>= 8 recommended)", 1, 64)
              .add("cutoff", &S::cutoff,
                  "Fresnel branches whose throughput falls below this go on by Russian roulette", 0,
                  1)
              .add("ior", &S::ior, "refractive index of water", 1, 3)
              .add("dispersion", &S::dispersion, "per-channel IOR R 1.3315, G 1.3354, B 1.3396")
              .add("sun_diameter", &S::sun_diameter,
                  "angular diameter of the sun, degrees (soft shadows, glints)", 0, 30)
              .add("caustics", &S::caustics,
                  "light through the water onto the proxy: sun photons, the sky traced through the "
                  "water surface, the light the surface traps on the leaf under it; 0 = the "
                  "droplets block sun and sky like opaque glass (matches a renderer whose glass "
                  "blocks shadow rays)")
              .add("photons", &S::photons,
                  "photons per pixel^2 of each droplet's sun cross-section at 16 spp (scales with "
                  "spp/16)",
                  0, 1e6)
              .add("caustic_radius", &S::caustic_radius,
                  "Gaussian sigma of the caustic density estimate, pixels (its resolution: a wider "
                  "kernel blurs a droplet's focus)",
                  0, 50)
              .add("sky", &S::sky, { { "solve", RenderSky::Solve }, { "sh", RenderSky::Sh } },
                  "unoccluded sky irradiance: solve = C_p*L_env of the solve (I_naug = photo), sh "
                  "= the panorama's SH")
              .add("specular", &S::specular,
                  "add the solve's k (n.h)^alpha sun term (the albedo texture already holds it)")
              .add("shadows", &S::shadows,
                  "sun visibility through the droplets (0 = droplets cast no shadow)")
              .add("env_occlusion", &S::env_occlusion,
                  "change of sky light near droplets (cosine rays)")
              .add("env_rays", &S::env_rays,
                  "cone rays per pixel and nearby droplet for the sky-light change at 16 spp "
                  "(scales with spp/16; stratified)",
                  1, 4096)
              .add("water_rays", &S::water_rays,
                  "sky-under-water paths per map node (every 2nd pixel under a droplet) at 16 spp "
                  "(scales with spp/16)",
                  1, 4096)
              .add("env_step", &S::env_step,
                  "sky-light change sampled every env_step pixels and interpolated, except within "
                  "1.25 bounding radii of a droplet (1: every pixel)",
                  1, 16)
              .add("sun_glints", &S::sun_glints,
                  "rays leaving the droplets towards the sun see its disc")
              .add("env_filter", &S::env_filter,
                  "camera paths see the panorama and the sun disc averaged over the directions "
                  "their sample's stratum stands for (ray differentials): glints keep their energy "
                  "without fireflies; 0 = point lookups")
              .add("backplate", &S::backplate,
                  "camera paths leaving the droplets in a direction inside the photo's frame see "
                  "the photo there (its background taken as far away), fading to the panorama "
                  "over the frame's edge; 0 = the panorama everywhere")
              .add("trace_all", &S::trace_all,
                  "trace every pixel, not only the footprint (for checks)")
              .add("margin", &S::margin,
                  "sky-light footprint: droplet screen box grown by margin x its size", 0, 20)
              .add("esun", &S::esun, "override dfx:Esun of the solve (R,G,B)", 0, 1e9)
              .add("sundir", &S::sundir,
                  "override dfx:sundir of the solve (x,y,z towards the sun, in the scene's world: "
                  "the proxy's dfx:world_from_camera, else DropletFX's)",
                  -1e9, 1e9)
              .add("env_yaw", &S::env_yaw,
                  "turn the panorama about +Y, degrees (latlong.h: + turns the texel seen towards "
                  "+Z towards +X; 90 = Blender's equirect world)",
                  -360, 360)
              .add("dof", &S::dof,
                  "depth of field: a thin lens when aperture=, fstop= or the proxy's "
                  "dfx:lens_aperture (--dofestimate) is known (0: pinhole)")
              .add("focus", &S::focus,
                  "focus distance along the view axis, metres (default: the proxy's "
                  "dfx:focus_distance)",
                  1e-6, 1e9)
              .add("aperture", &S::aperture,
                  "lens radius, metres (= focal length / (2 f-number); default: from fstop=, "
                  "else the proxy's dfx:lens_aperture, else EXIF FNumber when focus is known)",
                  0, 10)
              .add("fstop", &S::fstop, "f-number of the lens (aperture = focal_length / (2 fstop))",
                  0.5, 1000)
              .add("focal_length", &S::focal_length,
                  "real focal length, mm (default: EXIF FocalLength, else 18 / tan(hfov/2), the "
                  "35 mm equivalent)",
                  0.1, 10000)
              .add("passes", &S::passes,
                  "write the compositor passes to this multi-layer EXR (as -o writes: -d, "
                  "--compression, colour tags): final = droplets over (photo * relight + delta), "
                  "and the droplet id")
              .add("tile", &S::tile,
                  "I/N: render only band I of N (rows (I-1)H/N to IH/N) and output it as an image "
                  "whose data window is the band (the display window stays the photo's); its "
                  "pixels equal the full render's bit for bit (--mergetiles joins the bands)");
    return table;
}

const OpDecl&
DropletRenderOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "DropletRender";
        d.verb = "dropletrender";
        d.help = "Ray-trace water droplets on the proxy (Embree): pushes I, I_aug, I_naug, M";
        d.description
            = "Paper §6 (Fig. 10-13); plugins/dropletrender/README.md. Scene: the proxy mesh from "
              "the PROXY image with\n"
              "the solve's albedo texture (Lambertian + the solve's specular k), the droplet "
              "meshes\n"
              "(water, IOR 1.333, exact unpolarised Fresnel, TIR), the sun (dfx:Esun, dfx:sundir "
              "of\n"
              "the solve, angular diameter) and the rescaled panorama (dfx:sh9 irradiance).\n"
              "Proxy radiance (docs/design.md units):\n"
              "  L = (a/pi)(E_sun max(n.l,0) s_sun + E_caustic + E_env(n) + dE_env) + k (n.h)^a "
              "s_sun E_sun\n"
              "I_naug: s_sun = 1, E_caustic = dE_env = 0 (reproduces the photo where albedo = "
              "photo /\n"
              "shading). I_aug: s_sun traced through the droplets, E_caustic from sun photons "
              "through\n"
              "the droplets (pixel-space density estimate), dE_env from cosine rays that hit "
              "droplets.\n"
              "Only the footprint (droplet screen boxes, their shadow and caustic) is traced; "
              "elsewhere\n"
              "I_aug == I_naug bit for bit, so --diffcomp returns the photo there.\n"
              "Stack order: photo proxy solve env [drops] --dropletrender  ->  I I_aug I_naug M\n"
              "(I = the photo item unchanged; M has one channel A). Without a mesh list (or with "
              "an\n"
              "empty one) the outputs are the photo itself and M = 0: identity. drops may come\n"
              "from a mesh file (dfxtool drop.obj / -i:frame=zup drop.obj, .ply, .gltf, .glb).\n"
              "Camera pose (the proxy's dfx:world_from_camera, --proxy:camera=): the drops,\n"
              "sundir= and the panorama are in the scene's world and are moved into DropletFX's\n"
              "camera-centred one (meshes by dfx_from_scene, panorama yaw = env_yaw - yaw).\n"
              "passes=FILE.exr writes the compositor layers (written as -o writes: -d, "
              "--compression,\n"
              "the photo's colour tags and metadata) from which\n"
              "  final = droplets over (photo * relight + delta)\n"
              "rebuilds the --diffcomp result: droplets.{R,G,B,A} (premultiplied droplet colour, "
              "A = M),\n"
              "relight.{R,G,B} (light ratio with/without droplets on the uncovered part), "
              "delta.{R,G,B}\n"
              "(what the ratio misses), shadow.Y, caustic.{R,G,B} (for grading) and id (input "
              "mesh index\n"
              "+ 1 of the droplet the pixel sees, 0 = none; listed in dfx:droplet_ids).";
        d.inputs = { { "photo", PortKind::Colour, "the photograph (scene-linear)" },
            { "proxy", PortKind::Data, "PROXY image: N.X,N.Y,N.Z,P.X,P.Y,P.Z,A + camera" },
            { "solve", PortKind::Data, "SOLVE image: albedo.RGB, specular.k, dfx:Esun/sundir" },
            { "env", PortKind::Colour, "rescaled lat-long panorama (dfx:sh9)" },
            { "drops", PortKind::Mesh, "droplet meshes (world metres)", true } };
        d.outputs = { { "I", PortKind::Colour, "the photo, unchanged" },
            { "I_aug", PortKind::Colour, "render with the droplets" },
            { "I_naug", PortKind::Colour, "render without the droplets" },
            { "M", PortKind::Data, "droplet coverage in [0,1] (channel A)" } };
        d.params = dropletrender_params().declarations();
        return d;
    }();
    return d;
}

bool
DropletRenderOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    DropletRenderSettings s;
    if (!dropletrender_params().parse(params, s, ctx))
        return false;
    s.progress = ctx.progress;
    if (!s.passes.empty() && !OIIO::Strutil::iends_with(s.passes, ".exr"))
        return ctx.fail(
            "passes=" + s.passes + ": the passes are a multi-layer image; give an .exr file name");
    // Each frame of a sequence has its own noise unless seed= fixes it.
    s.seed = ctx.seed_for_frame(s.seed, params.has("seed"));

    const Item& full_photo = inputs[0];
    // A tile: the band is traced (photons, adaptive sampling and the sky-light
    // grid still see the whole image, so its pixels are the full render's) and
    // every output is cropped to it.
    TileSplit tile;
    OIIO::ROI roi;
    std::string why;
    if (!tile_band(full_photo.image->spec(), s.tile, tile, roi, &why))
        return ctx.fail("tile=" + s.tile + ": " + why);
    auto crop = [&](ImageBuf& b) {
        if (!tile.defined())
            return true;
        ImageBuf cropped;
        if (!crop_to(cropped, b, roi))
            return ctx.fail("tile=" + s.tile + ": " + cropped.geterror());
        b = std::move(cropped);
        return true;
    };
    Item photo = full_photo;
    if (tile.defined()) {
        auto cropped = std::make_shared<ImageBuf>(*full_photo.image);
        if (!crop(*cropped))
            return false;
        photo.image = cropped;
    }
    static const MeshList no_meshes;
    const bool have_meshes = inputs.size() > 4 && inputs[4].meshes;
    const MeshList& drops = have_meshes ? *inputs[4].meshes : no_meshes;

    s.make_passes = !s.passes.empty();
    DropletRenderResult result;
    droplet_render(result, *full_photo.image, *inputs[1].image, *inputs[2].image, *inputs[3].image,
        drops, s, roi, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    if (!have_meshes)
        ctx.info("no droplet meshes on the stack: identity (outputs are the photo, M = 0)");
    else if (have_meshes && drops.empty())
        ctx.warn("the droplet mesh list is empty: identity (outputs are the photo, M = 0)");

    // The passes: the host writes them as it writes -o (its -d and
    // --compression, the photo's colour tags), with the plate's metadata
    // and the proxy's dfx: attributes; a tile's are cropped to the band.
    auto push_passes = [&] {
        if (s.passes.empty())
            return true;
        copy_dfx_metadata(result.passes.specmod(), inputs[1].image->spec());
        if (!crop(result.passes))
            return false;
        ctx.side_outputs.push_back({ s.passes,
            Item::colour(std::move(result.passes), photo.colorspace, "dropletrender"), "passes" });
        return true;
    };
    if (result.identity) {
        // Identity is free: the same shared photo image three times, M = 0.
        if (!push_passes() || !crop(result.M))
            return false;
        outputs = { photo, photo, photo, Item::data(std::move(result.M), "dropletrender") };
        return true;
    }
    const DropletRenderStats& st = result.stats;
    ctx.info("traced " + std::to_string(st.traced_pixels)
        + " pixels = " + std::to_string(100.0 * st.traced_fraction) + " % of the image; "
        + std::to_string(st.droplets) + " droplets (" + std::to_string(st.droplet_triangles)
        + " triangles), proxy " + std::to_string(st.proxy_triangles) + " triangles, "
        + std::to_string(st.camera_rays) + " camera rays");
    ctx.info("photons " + std::to_string(st.photons_emitted) + ": power entering "
        + fmt3(st.photon_power_entering) + ", reaching the leaf " + fmt3(st.photon_power_deposited)
        + ", escaped " + fmt3(st.photon_power_escaped) + ", lost at the depth cap "
        + fmt3(st.photon_power_lost));
    ctx.info("under water: " + std::to_string(st.wet_pixels) + " map nodes x "
        + std::to_string(st.water_rays) + " paths; the surface traps "
        + fmt3(st.sun_trapped_fraction) + " more sun light on the leaf under the droplets");
    ctx.info("photon pass " + std::to_string(st.photon_seconds) + " s, camera pass "
        + std::to_string(st.camera_seconds) + " s, " + std::to_string(st.total_rays)
        + " rays in all");
    if (st.lens_aperture > 0)
        ctx.info(
            OIIO::Strutil::fmt::format("depth of field: lens radius {:.4g} m focused at {:.4g} "
                                       "m; circles of confusion up to {:.1f} px",
                st.lens_aperture, st.lens_focus, st.max_coc_pixels));
    if (st.max_coc_pixels > k_dof_max_coc_pixels)
        ctx.warn(OIIO::Strutil::fmt::format("depth of field: circles of confusion up to {:.0f} px; "
                                            "the traced footprint grows by at most {} px, so the "
                                            "blur of a change is cut there",
            st.max_coc_pixels, k_dof_max_coc_pixels));
    ctx.info("I_naug vs photo on proxy pixels: mean relative difference "
        + std::to_string(100.0 * st.naug_mean_relative_error) + " %");
    if (st.naug_mean_relative_error > 0.01)
        ctx.warn("I_naug differs from the photo by "
            + std::to_string(100.0 * st.naug_mean_relative_error)
            + " % on proxy pixels (albedo clamped, or the panorama's SH irradiance differs "
              "from the solve's sky); the composite stays consistent");

    for (ImageBuf* b : { &result.I_aug, &result.I_naug, &result.M })
        copy_dfx_metadata(b->specmod(), inputs[1].image->spec());
    if (!push_passes())
        return false;
    for (ImageBuf* b : { &result.I_aug, &result.I_naug, &result.M })
        if (!crop(*b))
            return false;
    outputs = { photo, Item::colour(std::move(result.I_aug), photo.colorspace, "dropletrender"),
        Item::colour(std::move(result.I_naug), photo.colorspace, "dropletrender"),
        Item::data(std::move(result.M), "dropletrender") };
    return true;
}

} // namespace dfx
