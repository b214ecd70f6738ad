// SPDX-License-Identifier: Apache-2.0
// The small problem of MaterialStrokeSolve (paper §4.3 and eq. 4): given, per
// colour channel c, a linear model of the stroke pixels
//
//     I_pc ≈ E_c · X_pc + L_c · Y_pc + S_c · Z_pc
//
// (X: the sun's diffuse factor, Y: the sky's, Z: the specular lobe k·(n·h)^α·s, S ≥ 0
// the specular colour, see stroke_solve.h), find θ = (E, L, S) minimising the squared
// residual subject to the colour-order constraints of the paper, closed with a margin ε:
//     E_R ≥ E_G + ε ≥ E_B + 2ε,  E_B ≥ 0,     L_B ≥ L_G + ε ≥ L_R + 2ε,  L_R ≥ 0.
// The substitution E_B = z0, E_G = z0 + z1, E_R = z0 + z1 + z2, L_R = z3, L_G = z3 + z4,
// L_B = z3 + z4 + z5 turns them into plain lower bounds on z (z0, z3 ≥ 0; the others
// ≥ ε), and the bounded least squares is solved exactly by enumerating the active sets
// (2⁶ for E, L; 2⁹ with S; docs/design.md §6.1).
#pragma once

#include <array>

namespace dfx {

/// Per-channel sufficient statistics of the linear model over the stroke pixels.
struct LightNormalEquations {
    std::array<double, 3> xx {}, xy {}, yy {}, xi {}, yi {}, ii {};
    std::array<double, 3> xz {}, yz {}, zz {}, zi {}; ///< specular column (0: no specular)
    void add(int channel, double x, double y, double value, double z = 0.0)
    {
        xx[channel] += x * x;
        xy[channel] += x * y;
        yy[channel] += y * y;
        xi[channel] += x * value;
        yi[channel] += y * value;
        ii[channel] += value * value;
        xz[channel] += x * z;
        yz[channel] += y * z;
        zz[channel] += z * z;
        zi[channel] += z * value;
    }
};

/// An optional soft prior fixing the split of the light between sun and sky when
/// the data cannot (docs/design.md §6.2): weight² · ((1−φ)·cos̄·E_c − φ·C̄·L_c)² per
/// channel, φ the sun fraction of the total irradiance on the mean normal.
struct SunFractionPrior {
    bool enabled = false;
    double sun_fraction = 0.6; ///< φ
    double mean_cos = 1.0; ///< max(n̄·l, 0) on the mean stroke normal
    double mean_C = 3.14159265358979323846; ///< C(n̄)
    double weight2 = 0.0; ///< weight² (relative to the data, chosen by the caller)
};

struct LightSolution {
    std::array<double, 3> E {}, L {};
    std::array<double, 3> S {}; ///< specular colour (0 when there is no specular column)
    double cost = 0; ///< Σ residual² (data + prior), up to the constant Σ I²
    double unconstrained_cost = 0; ///< same without the colour-order constraints
    /// The lights of that unconstrained optimum (minimum-norm when singular).
    std::array<double, 3> unconstrained_E {}, unconstrained_L {};
    double data_ii = 0; ///< Σ I² of the data: cost + data_ii is the residual sum of squares
    /// Which ordering constraints bind at the optimum (multiplier > 0):
    /// [E_B≥0, E_G≥E_B+ε, E_R≥E_G+ε, L_R≥0, L_G≥L_R+ε, L_B≥L_G+ε].
    std::array<bool, 6> active {};
    bool any_order_active() const { return active[1] || active[2] || active[4] || active[5]; }
    bool ok = false;
};

/// The white-balance half of the gauge (docs/design.md §6.2) as an equality on the
/// lights: the total irradiance T_c = E_c·cos̄ + C̄·L_c on the mean stroke normal is
/// neutral, T_R = T_G = T_B. In the substituted variables it ties the sky's steps to
/// the sun's, L_G − L_R = κ·(E_R − E_G) and L_B − L_G = κ·(E_G − E_B) with κ = cos̄/C̄,
/// so the problem keeps 4 free variables (7 with S) and is solved as exactly.
struct WhiteBalanceConstraint {
    bool enabled = false;
    double mean_cos = 1.0; ///< max(n̄·l, 0) on the mean stroke normal (≥ 0)
    double mean_C = 3.14159265358979323846; ///< C(n̄)
};

/// A sky of a given colour instead of the sky's colour order (`sky=surroundings` or
/// `sky=colour`, docs/design.md §6.1): L_c = μ·colour_c with μ ≥ 0 the one unknown of
/// the sky, so L_R = z3 = colour_R·μ, z4 = (colour_G − colour_R)·μ and
/// z5 = (colour_B − colour_G)·μ are no longer bounded; the sun keeps its order. It fixes
/// the per-channel gauge, so it excludes the white-balance constraint.
struct SkyColourConstraint {
    bool enabled = false;
    std::array<double, 3> colour { 1, 1, 1 }; ///< > 0 per channel (any scale)
};

/// Solve the bounded problem exactly. `margin` is ε (≥ 0). With `white_balance`
/// enabled, the lights also satisfy T_R = T_G = T_B exactly (the sky's order margins
/// become κ·ε). With `sky_colour` enabled (which takes precedence over
/// `white_balance`), L = μ·colour with μ ≥ 0; `active[3]` then reports μ ≥ 0 and
/// active[4], active[5] stay false.
LightSolution solve_lights_constrained(const LightNormalEquations& ne,
    const SunFractionPrior& prior, double margin, const WhiteBalanceConstraint& white_balance = {},
    const SkyColourConstraint& sky_colour = {});

} // namespace dfx
