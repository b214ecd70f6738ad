// SPDX-License-Identifier: Apache-2.0
// The units of the shading model every operator shares (paper eq. 1,
// docs/design.md §1): a pixel of albedo a under sun irradiance E_sun and a
// uniform sky of radiance L_env reflects
//   I = (a/π)·(E_sun·max(n·l, 0)·s_sun + C_p·L_env)
// where C_p = ∫_Ω (n·ω) dω is the sky's cosine-weighted solid angle seen by
// the pixel's normal n.
#pragma once

#include <Imath/ImathVec.h>

#include <dfx/constants.h>

namespace dfx {

/// How much of the sky a normal sees (C_p).
///  - Hemisphere: an unoccluded hemisphere, C_p = π (the paper's default).
///  - Skydome: only the sky above the horizon lights, the ground below is
///    black: C_p = π(1 + n·up)/2 with up = world +Y.
///  - Visibility: C_p = π·V_p with V_p the cosine-weighted open-sky fraction the
///    proxy leaves (dfx/sky_visibility.h); sky_factor() gives its unoccluded value π.
enum class SkyModel { Hemisphere, Skydome, Visibility };

/// C_p of unit normal n (world frame, +Y up).
inline double
sky_factor(SkyModel model, const Imath::V3d& n)
{
    return model == SkyModel::Skydome ? 0.5 * k_pi * (1.0 + n.y) : k_pi;
}

/// The names SkyModel has on the command line and in dfx:Cmodel metadata.
inline const char*
sky_model_name(SkyModel model)
{
    return model == SkyModel::Hemisphere ? "hemisphere"
        : model == SkyModel::Skydome     ? "skydome"
                                         : "visibility";
}

} // namespace dfx
