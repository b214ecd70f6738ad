// SPDX-License-Identifier: Apache-2.0
#include "light_lsq.h"

#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace dfx {

namespace {

using Mat9 = Eigen::Matrix<double, 9, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;
// Up to 9 × 9 on the stack: the active-set enumeration below solves up to 512
// small systems per call, and heap matrices made that allocation-bound.
using MatUpTo9 = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 9, 9>;
using VecUpTo9 = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 9, 1>;

// θ = T·z: θ = (E_R, E_G, E_B, L_R, L_G, L_B, S_R, S_G, S_B),
// z = (E_B, E_G−E_B, E_R−E_G, L_R, L_G−L_R, L_B−L_G, S_R, S_G, S_B).
Mat9
substitution_matrix()
{
    Mat9 T = Mat9::Zero();
    T(0, 0) = T(0, 1) = T(0, 2) = 1; // E_R = z0 + z1 + z2
    T(1, 0) = T(1, 1) = 1; // E_G = z0 + z1
    T(2, 0) = 1; // E_B = z0
    T(3, 3) = 1; // L_R = z3
    T(4, 3) = T(4, 4) = 1; // L_G = z3 + z4
    T(5, 3) = T(5, 4) = T(5, 5) = 1; // L_B = z3 + z4 + z5
    T(6, 6) = T(7, 7) = T(8, 8) = 1; // S_c
    return T;
}

} // namespace

LightSolution
solve_lights_constrained(const LightNormalEquations& ne, const SunFractionPrior& prior,
    double margin, const WhiteBalanceConstraint& white_balance,
    const SkyColourConstraint& sky_colour)
{
    // Cost(θ) = θᵀHθ − 2gᵀθ + Σ I², per channel over the columns (X, Y, Z).
    Mat9 H = Mat9::Zero();
    Vec9 g = Vec9::Zero();
    double total_ii = 0;
    bool with_specular = false;
    for (int c = 0; c < 3; ++c) {
        double xx = ne.xx[c], xy = ne.xy[c], yy = ne.yy[c];
        if (prior.enabled) {
            const double pe = (1.0 - prior.sun_fraction) * prior.mean_cos;
            const double pl = -prior.sun_fraction * prior.mean_C;
            xx += prior.weight2 * pe * pe;
            xy += prior.weight2 * pe * pl;
            yy += prior.weight2 * pl * pl;
        }
        H(c, c) = xx;
        H(c, 3 + c) = H(3 + c, c) = xy;
        H(3 + c, 3 + c) = yy;
        H(c, 6 + c) = H(6 + c, c) = ne.xz[c];
        H(3 + c, 6 + c) = H(6 + c, 3 + c) = ne.yz[c];
        H(6 + c, 6 + c) = ne.zz[c];
        g(c) = ne.xi[c];
        g(3 + c) = ne.yi[c];
        g(6 + c) = ne.zi[c];
        total_ii += ne.ii[c];
        with_specular = with_specular || ne.zz[c] > 0;
    }
    const int nfull = with_specular ? 9 : 6;
    LightSolution out;

    // θ = T·z over the free variables z. Without white balance z is the full
    // substitution (z0..z5 [, S]); with it, z4 = κ·z2 and z5 = κ·z1 are eliminated
    // and z = (z0, z1, z2, z3 [, S]). With a given sky colour z3 is μ instead and
    // (L_R, z4, z5) = μ·(colour_R, colour_G − colour_R, colour_B − colour_G).
    const bool fixed_sky = sky_colour.enabled;
    const bool wb = !fixed_sky && white_balance.enabled && white_balance.mean_cos >= 0
        && white_balance.mean_C > 0;
    const double kappa = wb ? white_balance.mean_cos / white_balance.mean_C : 0.0;
    Mat9 reduce = Mat9::Identity(); // z_full = reduce·z
    int nvar = nfull;
    int full_of[9];
    for (int i = 0; i < 9; ++i)
        full_of[i] = i;
    if (wb || fixed_sky) {
        reduce = Mat9::Zero();
        const int keep[7] = { 0, 1, 2, 3, 6, 7, 8 };
        nvar = with_specular ? 7 : 4;
        for (int r = 0; r < nvar; ++r) {
            reduce(keep[r], r) = 1;
            full_of[r] = keep[r];
        }
        if (wb) {
            reduce(4, 2) = kappa; // z4 = κ z2: L_G − L_R = κ (E_R − E_G)
            reduce(5, 1) = kappa; // z5 = κ z1: L_B − L_G = κ (E_G − E_B)
        } else {
            const std::array<double, 3>& s = sky_colour.colour;
            reduce(3, 3) = s[0]; // L_R = colour_R μ
            reduce(4, 3) = s[1] - s[0]; // L_G − L_R
            reduce(5, 3) = s[2] - s[1]; // L_B − L_G
        }
    }
    const Mat9 T = substitution_matrix() * reduce;
    const Mat9 Hz = T.transpose() * H * T;
    const Vec9 gz = T.transpose() * g;
    Vec9 lower = Vec9::Zero();
    for (int r = 0; r < nvar; ++r) {
        const int f = full_of[r];
        lower(r) = (f == 1 || f == 2 || f == 4 || f == 5) ? margin : 0.0;
    }

    // Optimum without the order bounds (minimum-norm when singular), for the report.
    {
        const MatUpTo9 Hn = Hz.topLeftCorner(nvar, nvar);
        const VecUpTo9 gn = gz.head(nvar);
        Eigen::CompleteOrthogonalDecomposition<MatUpTo9> cod(Hn);
        const VecUpTo9 zu = cod.solve(gn);
        out.unconstrained_cost = zu.dot(Hn * zu) - 2.0 * gn.dot(zu);
        Vec9 z_full = Vec9::Zero();
        z_full.head(nvar) = zu;
        const Vec9 theta_u = T * z_full;
        for (int c = 0; c < 3; ++c) {
            out.unconstrained_E[c] = theta_u(c);
            out.unconstrained_L[c] = theta_u(3 + c);
        }
    }

    // Exact solution: enumerate the active sets of the lower bounds; each gives a
    // reduced linear system; keep the feasible candidate of lowest cost (a convex QP,
    // so that is the optimum).
    const double scale = std::max(1e-300, gz.head(nvar).cwiseAbs().maxCoeff());
    double best_cost = std::numeric_limits<double>::infinity();
    Vec9 best_z = lower;
    int best_mask = (1 << nvar) - 1;
    for (int mask = 0; mask < (1 << nvar); ++mask) {
        int free_index[9], nfree = 0;
        for (int i = 0; i < nvar; ++i)
            if (!(mask & (1 << i)))
                free_index[nfree++] = i;
        Vec9 z = lower;
        if (nfree > 0) {
            MatUpTo9 A(nfree, nfree);
            VecUpTo9 b(nfree);
            for (int r = 0; r < nfree; ++r) {
                b(r) = gz(free_index[r]);
                for (int k = 0; k < nvar; ++k)
                    if (mask & (1 << k))
                        b(r) -= Hz(free_index[r], k) * lower(k);
                for (int s = 0; s < nfree; ++s)
                    A(r, s) = Hz(free_index[r], free_index[s]);
            }
            Eigen::CompleteOrthogonalDecomposition<MatUpTo9> cod(A);
            const VecUpTo9 zf = cod.solve(b);
            if (!zf.allFinite())
                continue;
            bool feasible = true;
            for (int r = 0; r < nfree; ++r) {
                if (zf(r) < lower(free_index[r]) - 1e-12 * (1.0 + std::abs(zf(r)))) {
                    feasible = false;
                    break;
                }
                z(free_index[r]) = std::max(zf(r), lower(free_index[r]));
            }
            if (!feasible)
                continue;
        }
        const double cost = z.dot(Hz * z) - 2.0 * gz.dot(z);
        if (!std::isfinite(best_cost) || cost < best_cost - 1e-15 * std::abs(best_cost)) {
            best_cost = cost;
            best_z = z;
            best_mask = mask;
        }
    }
    const Vec9 theta = T * best_z;
    for (int c = 0; c < 3; ++c) {
        out.E[c] = theta(c);
        out.L[c] = theta(3 + c);
        out.S[c] = with_specular ? theta(6 + c) : 0.0;
    }
    out.cost = best_cost;
    out.data_ii = total_ii;
    out.ok = std::isfinite(best_cost) && theta.allFinite();

    // A constraint binds when it costs something: the constrained optimum is worse
    // than the unconstrained one, and its multiplier (the gradient on the bound) is
    // positive. Only the six E/L constraints are reported.
    const double excess = best_cost - out.unconstrained_cost;
    const double noticeable = 1e-10 * std::max(total_ii, 1e-300);
    if (excess > noticeable) {
        const Vec9 gradient = 2.0 * (Hz * best_z - gz);
        for (int r = 0; r < nvar; ++r)
            if ((best_mask & (1 << r)) && gradient(r) > 1e-9 * scale && full_of[r] < 6) {
                out.active[full_of[r]] = true;
                // With white balance, a sun step at its bound holds the tied sky step
                // at its bound too (z5 = κ z1, z4 = κ z2).
                if (wb && full_of[r] == 1)
                    out.active[5] = true;
                if (wb && full_of[r] == 2)
                    out.active[4] = true;
            }
    }
    return out;
}

} // namespace dfx
