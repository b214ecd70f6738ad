// SPDX-License-Identifier: Apache-2.0
// The MaterialStrokeSolve operator: its one declaration and the glue from the
// dfxtool stack to stroke_solve().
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
            = "Model (paper eq. 1, docs/design.md §1 units), per stroke pixel p and channel c:\n"
              "  I = (a/pi)(E_sun max(n.l,0) s_sun + C_p L_env) + k (n.h)^alpha s_sun E_sun\n"
              "1. initialisation: diffuse model, one albedo per material, colour-order-\n"
              "   constrained least squares E_R>=E_G>=E_B, L_R<=L_G<=L_B (6 variables, exact);\n"
              "   sky=surroundings (or sky=colour): L_env = mu x the colour of the light the\n"
              "   photo's own surroundings (--photoenv) send the strokes (or sky_colour), only\n"
              "   mu >= 0 solved, the sun still ordered, the white balance fixed by it;\n"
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
              "dfx:sundir, dfx:Cmodel, dfx:iterations, dfx:residual, dfx:sun_uncertainty, dfx:sky\n"
              "(and dfx:sky_colour when fixed), camera.";
        d.inputs = { { "photo", PortKind::Colour, "the photo (scene-linear; R, G, B used)" },
            { "proxy", PortKind::Data,
                "PROXY image: N.X,N.Y,N.Z,P.X,P.Y,P.Z,A (world normal, position, coverage)" },
            { "strokes", PortKind::Data,
                "material strokes, first channel, label = round(value*255)" } };
        d.outputs = { { "solve", PortKind::Data,
            "albedo texture, specular, stroke mask; E_sun, L_env, sun as metadata" } };
        d.params = stroke_solve_params().declarations();
        return d;
    }();
    return d;
}

bool
MaterialStrokeSolveOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    StrokeSolveSettings settings;
    if (!stroke_solve_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    StrokeSolveResult result = stroke_solve(
        *inputs[0].image, *inputs[1].image, *inputs[2].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::data(std::move(result.solve), "strokesolve") };
    return true;
}

} // namespace dfx
