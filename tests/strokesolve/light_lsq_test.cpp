// SPDX-License-Identifier: Apache-2.0
// The colour-ordered light least squares (light_lsq.h) and the unbounded optimum it
// reports for the colour-order test. Oracle: without the white balance the unbounded
// problem separates into one 2 × 2 normal-equation system per channel, solved here by
// Cramer's rule; and for any θ, cost(θ) = cost(θ_u) + (θ − θ_u)ᵀH(θ − θ_u), so what the
// bounds add equals that quadratic form at the bounded optimum.
#include <array>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "light_lsq.h"

namespace {

struct Problem {
    dfx::LightNormalEquations ne;
};

/// N pixels of I_c = E_c·x + L_c·y + noise with x, y in (0, 1).
Problem
make_problem(const std::array<double, 3>& E, const std::array<double, 3>& L, unsigned seed)
{
    Problem pr;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::normal_distribution<double> gauss(0.0, 0.01);
    for (int p = 0; p < 400; ++p) {
        const double x = u(rng), y = u(rng);
        for (int c = 0; c < 3; ++c)
            pr.ne.add(c, x, y, E[c] * x + L[c] * y + gauss(rng));
    }
    return pr;
}

/// Σ (I − E x − L y)² − Σ I² from the sums, as the solver's cost is defined.
double
cost(const dfx::LightNormalEquations& ne, const std::array<double, 3>& E,
    const std::array<double, 3>& L)
{
    double f = 0;
    for (int c = 0; c < 3; ++c)
        f += E[c] * E[c] * ne.xx[c] + 2 * E[c] * L[c] * ne.xy[c] + L[c] * L[c] * ne.yy[c]
            - 2 * (E[c] * ne.xi[c] + L[c] * ne.yi[c]);
    return f;
}

void
expect_unbounded_optimum(const dfx::LightSolution& s, const dfx::LightNormalEquations& ne)
{
    for (int c = 0; c < 3; ++c) {
        const double det = ne.xx[c] * ne.yy[c] - ne.xy[c] * ne.xy[c];
        const double e = (ne.xi[c] * ne.yy[c] - ne.yi[c] * ne.xy[c]) / det;
        const double l = (ne.yi[c] * ne.xx[c] - ne.xi[c] * ne.xy[c]) / det;
        EXPECT_NEAR(s.unconstrained_E[c], e, 1e-9 * (1 + std::abs(e))) << "channel " << c;
        EXPECT_NEAR(s.unconstrained_L[c], l, 1e-9 * (1 + std::abs(l))) << "channel " << c;
    }
    EXPECT_NEAR(cost(ne, s.unconstrained_E, s.unconstrained_L), s.unconstrained_cost,
        1e-9 * std::abs(s.unconstrained_cost));
}

/// The bounded solve of `pr`, its unbounded optimum checked against the oracle.
dfx::LightSolution
solve_checked(const Problem& pr)
{
    const dfx::LightSolution s = solve_lights_constrained(pr.ne, {}, 1e-6);
    EXPECT_TRUE(s.ok);
    expect_unbounded_optimum(s, pr.ne);
    return s;
}

} // namespace

TEST(LightLsq, UnboundedOptimumInsideTheOrder)
{
    const dfx::LightSolution s
        = solve_checked(make_problem({ 3.0, 2.6, 2.2 }, { 0.2, 0.26, 0.34 }, 1));
    EXPECT_FALSE(s.any_order_active());
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(s.E[c], s.unconstrained_E[c], 1e-9);
        EXPECT_NEAR(s.L[c], s.unconstrained_L[c], 1e-9);
    }
}

TEST(LightLsq, WhatTheBoundsAddIsTheQuadraticForm)
{
    // A sun bluer than the sky: the order binds.
    const Problem pr = make_problem({ 2.2, 2.6, 3.0 }, { 0.34, 0.26, 0.2 }, 2);
    const dfx::LightSolution s = solve_checked(pr);
    EXPECT_TRUE(s.any_order_active());
    double form = 0;
    for (int c = 0; c < 3; ++c) {
        const double de = s.E[c] - s.unconstrained_E[c], dl = s.L[c] - s.unconstrained_L[c];
        form += de * de * pr.ne.xx[c] + 2 * de * dl * pr.ne.xy[c] + dl * dl * pr.ne.yy[c];
    }
    EXPECT_GT(s.cost - s.unconstrained_cost, 0.0);
    EXPECT_NEAR(s.cost - s.unconstrained_cost, form, 1e-9 * (1 + form));
    EXPECT_NEAR(cost(pr.ne, s.E, s.L), s.cost, 1e-9 * std::abs(s.cost));
}
