// SPDX-License-Identifier: Apache-2.0
// The MaterialStrokeSolve operator: its one declaration and the glue from the
// dfxtool stack to stroke_solve().
#include <cmath>
#include <cstdio>
#include <limits>

#include <dfx/metadata.h>

#include "stroke_solve.h"

using OIIO::ImageBuf;

namespace dfx {

const OpDecl&
MaterialStrokeSolveOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "MaterialStrokeSolve";
        d.verb = "strokesolve";
        d.help = "Recover E_sun, L_env, albedo and specular from material strokes (paper "
                 "§4.3-4.4, Algorithm 1)";
        d.description
            = "Model (paper eq. 1, DESIGN.md §2 units), per stroke pixel p and channel c:\n"
              "  I = (a/pi)(E_sun max(n.l,0) s_sun + C_p L_env) + k (n.h)^alpha s_sun E_sun\n"
              "1. initialisation: diffuse model, one albedo per material, colour-order-\n"
              "   constrained least squares E_R>=E_G>=E_B, L_R<=L_G<=L_B (6 variables, exact);\n"
              "2. Algorithm 1: eq. 3 (per-pixel a, k in [0,1]: data + gamma1 m_p |grad a|^2 +\n"
              "   gamma2 |a_i - a_(i-1)|^2 + gamma3 |grad k|^2, FISTA) then eq. 4 (E, L with the\n"
              "   colour constraints) until |dE|^2 + |dL|^2 <= threshold or max_iterations;\n"
              "3. gauge (only a*E, a*L, E/L are identifiable): gauge=mean_albedo makes the total\n"
              "   irradiance on the mean stroke normal neutral and the mean stroke albedo\n"
              "   luminance = mean_albedo; gauge=region makes the mean albedo of stroke label\n"
              "   gauge_label = known_albedo;\n"
              "4. albedo texture for every proxy pixel: a = pi I / (E max(n.l,0) + C L), clamped.\n"
              "Sun: sundir=x,y,z (world, towards the sun) or sun_azimuth=/sun_elevation= (deg;\n"
              "azimuth from -Z towards +X, elevation above the horizon, +Y up), else the\n"
              "proxy's dfx:sundir metadata, else sun=auto (minimises the eq. 2 residual over the\n"
              "upper hemisphere and reports a 95% uncertainty radius).\n"
              "Strokes: first channel, label = round(value*255): 0 none, 1..127 material k lit,\n"
              "129..255 material k-128 in shadow (s_sun = 0).\n"
              "Stack order: photo proxy strokes --strokesolve  -> SOLVE (data): albedo.R,G,B,\n"
              "specular.k, stroke.mask, stroke_albedo.R,G,B; metadata dfx:Esun, dfx:Lenv,\n"
              "dfx:sundir, dfx:Cmodel, dfx:iterations, dfx:residual, dfx:sun_uncertainty, camera.";
        d.inputs = { { "photo", PortKind::Colour, "the photo (scene-linear; R, G, B used)" },
            { "proxy", PortKind::Data,
                "PROXY image: N.X,N.Y,N.Z,P.X,P.Y,P.Z,A (world normal, position, coverage)" },
            { "strokes", PortKind::Data,
                "material strokes, first channel, label = round(value*255)" } };
        d.outputs = { { "solve", PortKind::Data,
            "albedo texture, specular, stroke mask; E_sun, L_env, sun as metadata" } };
        const double inf = std::numeric_limits<double>::infinity();
        using T = ParamType;
        // { name, type, default, help, min, max, choices, list_size }
        auto F = [](const char* name, const char* def, double lo, double hi, const char* help) {
            return ParamDesc { name, T::Float, def, help, lo, hi };
        };
        d.params = {
            { "sun", T::Enum, "auto",
                "auto: estimate the sun direction from the strokes (used when no sundir=, "
                "sun_azimuth=/sun_elevation= or dfx:sundir metadata is given); fixed: "
                "require one of those",
                -inf, inf, { "auto", "fixed" } },
            { "sundir", T::FloatList, "",
                "sun direction x,y,z (world, unit or not, towards the sun; +Y up)", -inf, inf,
                {}, 3 },
            F("sun_azimuth", "0", -360, 360,
                "sun azimuth in degrees, from -Z (camera forward) towards +X; needs sun_elevation"),
            F("sun_elevation", "45", -90, 90, "sun elevation above the horizon in degrees"),
            F("alpha", "1", 0, 1e4, "specular exponent (paper: 1)"),
            F("gamma1", "5", 0, 1e6, "eq. 3 weight of the albedo smoothness"),
            F("gamma2", "3", 0, 1e6, "eq. 3 weight of |a_i - a_(i-1)|^2"),
            F("gamma3", "5", 0, 1e6, "eq. 3 weight of the specular smoothness"),
            F("s", "10", 0, 1e4, "m_p = 1 - 1/(1 + exp(-s(|grad I|^2 - c)))"),
            F("c", "0.15", -inf, inf, "m_p offset (see s)"),
            F("threshold", "1e-6", 0, 1e6,
                "T: stop when |dE|^2 + |dL|^2 <= T (E, L in linear pixel units)"),
            { "max_iterations", T::Int, "30", "cap of Algorithm 1 (0: initialisation only)", 0,
                100000 },
            { "Cmodel", T::Enum, "hemisphere",
                "C_p: hemisphere = pi (unoccluded), skydome = pi(1 + n.up)/2", -inf, inf,
                { "hemisphere", "skydome" } },
            { "specular_colour", T::Enum, "sun",
                "sun: highlights have the sun's colour, S = E_sun (paper); free: solve "
                "the highlight colour S with the lights (dfx:specular_colour)",
                -inf, inf, { "sun", "free" } },
            { "gauge", T::Enum, "mean_albedo",
                "mean_albedo: white-balanced light on the mean stroke normal and mean "
                "stroke albedo = mean_albedo; region: stroke label gauge_label has "
                "albedo known_albedo",
                -inf, inf, { "mean_albedo", "region" } },
            F("mean_albedo", "0.25", 1e-6, 1, "gauge=mean_albedo: mean stroke albedo (luminance)"),
            { "gauge_label", T::Int, "1", "gauge=region: the material label whose albedo is known",
                1, 127 },
            { "known_albedo", T::FloatList, "0.5,0.5,0.5", "gauge=region: albedo r,g,b of gauge_label",
                1e-6, 1, {}, 3 },
            F("sun_fraction", "0.6", 0.01, 0.99,
                "prior sun share of the irradiance on the mean normal, used only when sun and "
                "sky are not separable (flat strokes, no shadow strokes)"),
            F("min_separability", "1e-3", 0, 1,
                "below this sin^2 angle between the sun and sky columns the prior is used"),
        };
        return d;
    }();
    return d;
}

bool
MaterialStrokeSolveOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    const ImageBuf& photo = *inputs[0].image;
    const ImageBuf& proxy = *inputs[1].image;
    const ImageBuf& strokes = *inputs[2].image;

    StrokeSolveOptions o;
    o.alpha = params.get_float("alpha");
    o.gamma1 = params.get_float("gamma1");
    o.gamma2 = params.get_float("gamma2");
    o.gamma3 = params.get_float("gamma3");
    o.s = params.get_float("s");
    o.c = params.get_float("c");
    o.threshold = params.get_float("threshold");
    o.max_iterations = params.get_int("max_iterations");
    o.sky_model
        = params.get_string("Cmodel") == "skydome" ? SkyModel::Skydome : SkyModel::Hemisphere;
    o.gauge = params.get_string("gauge") == "region" ? GaugeMode::Region : GaugeMode::MeanAlbedo;
    o.mean_albedo = params.get_float("mean_albedo");
    o.free_specular_colour = params.get_string("specular_colour") == "free";
    o.gauge_label = params.get_int("gauge_label");
    const std::vector<float> known = params.get_floats("known_albedo");
    if (known.size() == 3)
        o.known_albedo = { known[0], known[1], known[2] };
    o.sun_fraction = params.get_float("sun_fraction");
    o.min_separability = params.get_float("min_separability");

    // Sun: explicit sundir > explicit azimuth/elevation > explicit sun=auto > metadata > auto.
    const bool explicit_auto = params.has("sun") && params.get_string("sun") == "auto";
    const bool want_fixed = params.has("sun") && params.get_string("sun") == "fixed";
    const bool has_angles = params.has("sun_azimuth") || params.has("sun_elevation");
    if (params.has("sundir") && has_angles)
        return ctx.fail("give either sundir= or sun_azimuth=/sun_elevation=, not both");
    if (explicit_auto && (params.has("sundir") || has_angles))
        return ctx.fail("sun=auto conflicts with an explicit sundir= or sun_azimuth=/"
                        "sun_elevation=");
    std::vector<float> metadata_sun;
    const bool has_metadata_sun = get_float_array(proxy.spec(), "dfx:sundir", metadata_sun, 3);
    if (params.has("sundir")) {
        const std::vector<float> v = params.get_floats("sundir");
        o.sundir = Imath::V3d(v[0], v[1], v[2]);
    } else if (has_angles) {
        if (!params.has("sun_elevation") || !params.has("sun_azimuth"))
            return ctx.fail("sun_azimuth= and sun_elevation= must be given together");
        o.sundir = sun_direction_from_angles(
            params.get_float("sun_azimuth"), params.get_float("sun_elevation"));
    } else if (!explicit_auto && has_metadata_sun) {
        o.sundir = Imath::V3d(metadata_sun[0], metadata_sun[1], metadata_sun[2]);
        ctx.info("sun direction from the proxy's dfx:sundir metadata");
    } else if (want_fixed) {
        return ctx.fail("sun=fixed needs sundir=x,y,z or sun_azimuth=/sun_elevation= (or "
                        "dfx:sundir metadata on the proxy)");
    } else {
        o.sun_auto = true;
    }

    ImageBuf dst;
    StrokeSolveResult result;
    std::string error;
    if (!stroke_solve(dst, photo, proxy, strokes, o, result, error, ctx.progress, ctx.nthreads))
        return ctx.fail(error);
    for (auto& w : result.warnings)
        ctx.warn(w);
    for (auto& i : result.infos)
        ctx.info(i);
    outputs = { Item::data(std::move(dst), "strokesolve") };
    return true;
}

} // namespace dfx
