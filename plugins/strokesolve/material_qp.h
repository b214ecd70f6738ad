// SPDX-License-Identifier: Apache-2.0
// Paper eq. 3 over the stroke pixels, with the lights fixed:
//
//   min_{a,k}  Σ_p Σ_c (A_pc·a_pc + B_pc·k_p − I_pc)²                 data (eq. 1)
//            + Σ_(p,q) γ1·m_pq·|a_p − a_q|²                            albedo smoothness
//            + γ2·Σ_p |a_p − a_p^(i−1)|²                               proximity to iteration i−1
//            + Σ_(p,q) γ3·(k_p − k_q)²                                 specular smoothness
//   subject to 0 ≤ a_pc ≤ 1, 0 ≤ k_p ≤ 1,
//
// with A_pc = (E_c·max(n·l,0)·s_p + C_p·L_c)/π and B_pc = max(n·h,0)^α·s_p·E_c; (p,q) the
// 4-neighbour pairs of pixels of the same material; optionally linear equalities on
// the albedo sums (the gauge, AlbedoSumConstraint). A box-constrained sparse convex QP,
// solved by projected accelerated gradient (FISTA, Beck–Teboulle 2009) with the
// gradient restart of O'Donoghue–Candès (2015). The smoothness terms are weighted
// graph Laplacians held as Eigen::SparseMatrix (row-major); the gradient sweep runs
// in parallel over fixed pixel blocks, so results do not depend on the thread count.
#pragma once

#include <array>
#include <vector>

#include <Eigen/SparseCore>

namespace dfx {

/// A linear equality on the albedos, Σ_{p ∈ pixels} Σ_c weight_c·a_pc = target: the
/// albedo half of the gauge (docs/design.md §6.2) held exactly inside eq. 3, so that
/// Algorithm 1 is a block-coordinate descent on one objective (no rescaling between
/// the blocks). Constraints of one problem must not share an (pixel, channel) variable.
struct AlbedoSumConstraint {
    std::vector<int> pixels; ///< empty: every pixel
    std::array<double, 3> weight { 0, 0, 0 }; ///< ≥ 0
    double target = 0;
};

struct MaterialProblem {
    int n = 0; ///< stroke pixels
    std::vector<std::array<double, 3>> A, B, I; ///< per pixel and channel
    /// Weighted Laplacians L = D − W over the stroke pixels: Σ_(p,q) w(x_p − x_q)² = xᵀLx.
    Eigen::SparseMatrix<double, Eigen::RowMajor> laplacian_albedo, laplacian_specular;
    double gamma2 = 3.0;
    std::vector<AlbedoSumConstraint> albedo_constraints; ///< projected onto every sweep
};

struct MaterialSolveStats {
    int iterations = 0;
    double last_change = 0; ///< max |Δx| of the last sweep
    bool converged = false;
    double objective = 0;
};

/// Build the Laplacian of `pairs` with per-pair `weights` (n×n).
Eigen::SparseMatrix<double, Eigen::RowMajor> build_laplacian(
    int n, const std::vector<std::array<int, 2>>& pairs, const std::vector<double>& weights);

/// Solve eq. 3. `albedo` (n) and `specular` (n) are the warm start on entry and the
/// solution on return; `previous_albedo` is a^(i−1). `nthreads` 0 = all.
MaterialSolveStats solve_material_qp(const MaterialProblem& problem,
    const std::vector<std::array<double, 3>>& previous_albedo,
    std::vector<std::array<double, 3>>& albedo, std::vector<double>& specular, int max_iterations,
    double tolerance, int nthreads = 0);

/// The eq. 3 objective at (albedo, specular), for tests.
double material_objective(const MaterialProblem& problem,
    const std::vector<std::array<double, 3>>& previous_albedo,
    const std::vector<std::array<double, 3>>& albedo, const std::vector<double>& specular);

} // namespace dfx
