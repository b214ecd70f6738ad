// SPDX-License-Identifier: Apache-2.0
#include "material_qp.h"

#include <algorithm>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <dfx/parallel.h>

namespace dfx {

namespace {

constexpr int k_block = 2048; // fixed pixel blocks: partial sums combined in block order

// (L·x)_p for a row-major Laplacian and a strided vector x (stride values per pixel).
inline double
laplacian_row(const Eigen::SparseMatrix<double, Eigen::RowMajor>& L, int row, const double* x,
    int stride, int offset)
{
    double sum = 0;
    const int* outer = L.outerIndexPtr();
    const int* inner = L.innerIndexPtr();
    const double* value = L.valuePtr();
    for (int j = outer[row]; j < outer[row + 1]; ++j)
        sum += value[j] * x[inner[j] * stride + offset];
    return sum;
}

double
max_row_sum(const Eigen::SparseMatrix<double, Eigen::RowMajor>& L)
{
    double m = 0;
    for (int r = 0; r < L.rows(); ++r) {
        double s = 0;
        for (int j = L.outerIndexPtr()[r]; j < L.outerIndexPtr()[r + 1]; ++j)
            s += std::abs(L.valuePtr()[j]);
        m = std::max(m, s);
    }
    return m;
}

template <class F>
void
run_blocks(int n, int nthreads, F&& body)
{
    const int nblocks = (n + k_block - 1) / k_block;
    auto loop = [&] {
        tbb::parallel_for(
            tbb::blocked_range<int>(0, nblocks), [&](const tbb::blocked_range<int>& r) {
                for (int b = r.begin(); b < r.end(); ++b)
                    body(b, b * k_block, std::min(n, (b + 1) * k_block));
            });
    };
    run_with_threads(nthreads, loop);
}

} // namespace

Eigen::SparseMatrix<double, Eigen::RowMajor>
build_laplacian(
    int n, const std::vector<std::array<int, 2>>& pairs, const std::vector<double>& weights)
{
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(pairs.size() * 4);
    for (size_t i = 0; i < pairs.size(); ++i) {
        const int p = pairs[i][0], q = pairs[i][1];
        const double w = weights[i];
        triplets.emplace_back(p, p, w);
        triplets.emplace_back(q, q, w);
        triplets.emplace_back(p, q, -w);
        triplets.emplace_back(q, p, -w);
    }
    Eigen::SparseMatrix<double, Eigen::RowMajor> L(n, n);
    L.setFromTriplets(triplets.begin(), triplets.end());
    L.makeCompressed();
    return L;
}

double
material_objective(const MaterialProblem& pb, const std::vector<std::array<double, 3>>& previous,
    const std::vector<std::array<double, 3>>& albedo, const std::vector<double>& specular)
{
    std::vector<double> x(size_t(pb.n) * 4);
    for (int p = 0; p < pb.n; ++p) {
        for (int c = 0; c < 3; ++c)
            x[4 * p + c] = albedo[p][c];
        x[4 * p + 3] = specular[p];
    }
    double f = 0;
    for (int p = 0; p < pb.n; ++p) {
        for (int c = 0; c < 3; ++c) {
            const double r = pb.A[p][c] * albedo[p][c] + pb.B[p][c] * specular[p] - pb.I[p][c];
            const double d = albedo[p][c] - previous[p][c];
            f += r * r + pb.gamma2 * d * d
                + albedo[p][c] * laplacian_row(pb.laplacian_albedo, p, x.data(), 4, c);
        }
        f += specular[p] * laplacian_row(pb.laplacian_specular, p, x.data(), 4, 3);
    }
    return f;
}

MaterialSolveStats
solve_material_qp(const MaterialProblem& pb, const std::vector<std::array<double, 3>>& previous,
    std::vector<std::array<double, 3>>& albedo, std::vector<double>& specular, int max_iterations,
    double tolerance, int nthreads)
{
    MaterialSolveStats stats;
    const int n = pb.n;
    if (n == 0)
        return stats;

    // Lipschitz constant of the gradient (an upper bound on the Hessian's largest
    // eigenvalue): per-pixel data block 2·Σ_c v_c v_cᵀ with v_c = (A_c e_c, B_c) has
    // λ ≤ 2·Σ_c (A_c² + B_c²); the proximal term adds 2γ2; a Laplacian's λ_max is at
    // most 2·max degree (Gershgorin, row sums of |L| = 2·degree), times 2 from the square.
    double data_bound = 0;
    for (int p = 0; p < n; ++p) {
        double s = 0;
        for (int c = 0; c < 3; ++c)
            s += pb.A[p][c] * pb.A[p][c] + pb.B[p][c] * pb.B[p][c];
        data_bound = std::max(data_bound, 2.0 * s);
    }
    const double lap_bound
        = 2.0 * std::max(max_row_sum(pb.laplacian_albedo), max_row_sum(pb.laplacian_specular));
    const double lipschitz = data_bound + 2.0 * pb.gamma2 + lap_bound + 1e-12;
    const double step = 1.0 / lipschitz;

    // x: 4 values per pixel (a_R, a_G, a_B, k); y: the extrapolated point.
    std::vector<double> x(size_t(n) * 4), y, x_new(size_t(n) * 4);
    for (int p = 0; p < n; ++p) {
        for (int c = 0; c < 3; ++c)
            x[4 * p + c] = std::clamp(albedo[p][c], 0.0, 1.0);
        x[4 * p + 3] = std::clamp(specular[p], 0.0, 1.0);
    }
    y = x;
    const int nblocks = (n + k_block - 1) / k_block;
    std::vector<double> block_dot(nblocks), block_change(nblocks);
    double t = 1.0;
    for (int it = 0; it < max_iterations; ++it) {
        // Projected gradient step from y.
        run_blocks(n, nthreads, [&](int b, int begin, int end) {
            double dot = 0, change = 0;
            for (int p = begin; p < end; ++p) {
                const double* yp = &y[4 * p];
                double r[3];
                for (int c = 0; c < 3; ++c)
                    r[c] = pb.A[p][c] * yp[c] + pb.B[p][c] * yp[3] - pb.I[p][c];
                double gk = 2.0 * laplacian_row(pb.laplacian_specular, p, y.data(), 4, 3);
                for (int c = 0; c < 3; ++c) {
                    gk += 2.0 * r[c] * pb.B[p][c];
                    const double ga = 2.0 * r[c] * pb.A[p][c]
                        + 2.0 * laplacian_row(pb.laplacian_albedo, p, y.data(), 4, c)
                        + 2.0 * pb.gamma2 * (yp[c] - previous[p][c]);
                    x_new[4 * p + c] = std::clamp(yp[c] - step * ga, 0.0, 1.0);
                }
                x_new[4 * p + 3] = std::clamp(yp[3] - step * gk, 0.0, 1.0);
                for (int j = 0; j < 4; ++j) {
                    const size_t i = size_t(4) * p + j;
                    const double dx = x_new[i] - x[i];
                    dot += (y[i] - x_new[i]) * dx;
                    change = std::max(change, std::abs(dx));
                }
            }
            block_dot[b] = dot;
            block_change[b] = change;
        });
        double dot = 0, change = 0;
        for (int b = 0; b < nblocks; ++b) {
            dot += block_dot[b];
            change = std::max(change, block_change[b]);
        }
        stats.iterations = it + 1;
        stats.last_change = change;
        // Momentum, restarted when it points uphill (O'Donoghue–Candès gradient scheme).
        double beta;
        if (dot > 0) {
            t = 1.0;
            beta = 0.0;
        } else {
            const double t_next = 0.5 * (1.0 + std::sqrt(1.0 + 4.0 * t * t));
            beta = (t - 1.0) / t_next;
            t = t_next;
        }
        run_blocks(n, nthreads, [&](int, int begin, int end) {
            for (size_t i = size_t(begin) * 4; i < size_t(end) * 4; ++i) {
                y[i] = x_new[i] + beta * (x_new[i] - x[i]);
                x[i] = x_new[i];
            }
        });
        if (change <= tolerance) {
            stats.converged = true;
            break;
        }
    }
    for (int p = 0; p < n; ++p) {
        for (int c = 0; c < 3; ++c)
            albedo[p][c] = x[4 * p + c];
        specular[p] = x[4 * p + 3];
    }
    return stats;
}

} // namespace dfx
