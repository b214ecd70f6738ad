// SPDX-License-Identifier: Apache-2.0
#include "material_qp.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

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

// (L_a·x)_p for the three albedo channels and (L_k·x)_p for k in one pass over the
// row when both Laplacians share their sparsity pattern (they come from the same
// pixel pairs), else four passes.
inline void
laplacian_rows(const Eigen::SparseMatrix<double, Eigen::RowMajor>& La,
    const Eigen::SparseMatrix<double, Eigen::RowMajor>& Lk, bool same_pattern, int row,
    const double* x, double out[4])
{
    if (!same_pattern) {
        for (int c = 0; c < 3; ++c)
            out[c] = laplacian_row(La, row, x, 4, c);
        out[3] = laplacian_row(Lk, row, x, 4, 3);
        return;
    }
    const int* outer = La.outerIndexPtr();
    const int* inner = La.innerIndexPtr();
    const double* va = La.valuePtr();
    const double* vk = Lk.valuePtr();
    double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    for (int j = outer[row]; j < outer[row + 1]; ++j) {
        const double* xq = x + size_t(4) * inner[j];
        s0 += va[j] * xq[0];
        s1 += va[j] * xq[1];
        s2 += va[j] * xq[2];
        s3 += vk[j] * xq[3];
    }
    out[0] = s0, out[1] = s1, out[2] = s2, out[3] = s3;
}

bool
same_sparsity(const Eigen::SparseMatrix<double, Eigen::RowMajor>& a,
    const Eigen::SparseMatrix<double, Eigen::RowMajor>& b)
{
    if (a.rows() != b.rows() || a.nonZeros() != b.nonZeros() || !a.isCompressed()
        || !b.isCompressed())
        return false;
    return std::equal(a.outerIndexPtr(), a.outerIndexPtr() + a.rows() + 1, b.outerIndexPtr())
        && std::equal(a.innerIndexPtr(), a.innerIndexPtr() + a.nonZeros(), b.innerIndexPtr());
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

// Euclidean projection of v (4 values per pixel, the albedos at 0..2) onto
// {0 ≤ a ≤ 1, Σ_{p∈P} Σ_c w_c a_pc = target}: a = clamp(v − λ·w, 0, 1) with the λ
// that meets the sum (KKT of a separable quadratic). The sum is piecewise linear
// and non-increasing in λ: safeguarded Newton from the previous sweep's λ.

void
project_albedo_sum(const AlbedoSumConstraint& con, int n, const std::vector<double>& v,
    double& lambda, std::vector<double>& shift, std::array<double, 3>& global_shift, int nthreads)
{
    const int count = con.pixels.empty() ? n : int(con.pixels.size());
    auto pixel = [&](int i) { return con.pixels.empty() ? i : con.pixels[i]; };
    const int nblocks = (count + k_block - 1) / k_block;
    std::vector<double> block_sum(nblocks), block_slope(nblocks);
    // Σ w·clamp(v − λw, 0, 1) − target and its slope, in parallel over fixed blocks
    // summed in block order (deterministic for any thread count).
    auto evaluate = [&](double lam, double& slope) {
        run_blocks(count, nthreads, [&](int b, int begin, int end) {
            double sum = 0, sl = 0;
            for (int i = begin; i < end; ++i) {
                const double* vp = &v[size_t(4) * pixel(i)];
                for (int c = 0; c < 3; ++c) {
                    const double w = con.weight[c];
                    if (w == 0)
                        continue;
                    const double a = vp[c] - lam * w;
                    if (a <= 0)
                        continue;
                    if (a >= 1) {
                        sum += w;
                        continue;
                    }
                    sum += w * a;
                    sl -= w * w;
                }
            }
            block_sum[b] = sum, block_slope[b] = sl;
        });
        double sum = 0;
        slope = 0;
        for (int b = 0; b < nblocks; ++b)
            sum += block_sum[b], slope += block_slope[b];
        return sum - con.target;
    };
    double lo = -std::numeric_limits<double>::infinity(),
           hi = std::numeric_limits<double>::infinity();
    double lam = std::isfinite(lambda) ? lambda : 0.0;
    const double tolerance = 1e-13 * (std::abs(con.target) + 1.0);
    for (int it = 0; it < 100; ++it) {
        double slope;
        const double f = evaluate(lam, slope);
        if (std::abs(f) <= tolerance)
            break;
        (f > 0 ? lo : hi) = lam; // f > 0: the sum is too large, λ must grow
        double next
            = slope < 0 ? lam - f / slope : lam + (f > 0 ? 1.0 : -1.0) * (1.0 + std::abs(lam));
        if (std::isfinite(lo) && std::isfinite(hi) && !(next > lo && next < hi))
            next = 0.5 * (lo + hi);
        if (next == lam)
            break;
        lam = next;
    }
    lambda = lam;
    if (con.pixels.empty()) { // every pixel: one shift per channel
        for (int c = 0; c < 3; ++c)
            if (con.weight[c] != 0)
                global_shift[c] = lam * con.weight[c];
        return;
    }
    for (int i = 0; i < count; ++i)
        for (int c = 0; c < 3; ++c)
            if (con.weight[c] != 0) // channels of other constraints keep their shift
                shift[size_t(3) * pixel(i) + c] = lam * con.weight[c];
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

namespace {

// The eq. 3 objective at x (4 values per pixel).
double
objective_of(const MaterialProblem& pb, const std::vector<std::array<double, 3>>& previous,
    const std::vector<double>& x)
{
    std::vector<std::array<double, 3>> albedo(pb.n);
    std::vector<double> specular(pb.n);
    for (int p = 0; p < pb.n; ++p) {
        for (int c = 0; c < 3; ++c)
            albedo[p][c] = x[4 * p + c];
        specular[p] = x[4 * p + 3];
    }
    return material_objective(pb, previous, albedo, specular);
}

} // namespace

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

// One function on purpose (docs/design.md §6.3): the passes of a
// sweep share a dozen work arrays and feed each other's sums — the gradient
// pass also sums the gauge's Newton step, the clamp pass the momentum's dot
// product and the crossing test — so split into functions they would pass
// all of that state; they are marked (a) set-up, (b) gradient, (c) clamp,
// (d) momentum, (e) keep the better end point.
MaterialSolveStats
solve_material_qp(const MaterialProblem& pb, const std::vector<std::array<double, 3>>& previous,
    std::vector<std::array<double, 3>>& albedo, std::vector<double>& specular, int max_iterations,
    double tolerance, int nthreads)
{
    MaterialSolveStats stats;
    const int n = pb.n;
    if (n == 0)
        return stats;

    // (a) Set-up. Lipschitz constant of the gradient (an upper bound on the Hessian's largest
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
    const bool constrained = !pb.albedo_constraints.empty();
    const bool fused = same_sparsity(pb.laplacian_albedo, pb.laplacian_specular);
    // Start feasible for the albedo sums: the projection of the warm start.
    // Shift of each albedo variable by its constraint: λ·w_c, per channel for a
    // constraint over every pixel, per pixel (3n values) for pixel lists.
    std::vector<double> lambda(pb.albedo_constraints.size(), 0.0), shift;
    std::array<double, 3> global_shift { 0, 0, 0 };
    bool per_pixel_shift = false;
    for (const AlbedoSumConstraint& con : pb.albedo_constraints)
        per_pixel_shift = per_pixel_shift || !con.pixels.empty();
    if (per_pixel_shift)
        shift.assign(size_t(n) * 3, 0.0);
    auto shift_of = [&](int p, int c) {
        return global_shift[c] + (per_pixel_shift ? shift[size_t(3) * p + c] : 0.0);
    };
    if (constrained) {
        for (size_t j = 0; j < pb.albedo_constraints.size(); ++j)
            project_albedo_sum(
                pb.albedo_constraints[j], n, x, lambda[j], shift, global_shift, nthreads);
        for (int p = 0; p < n; ++p)
            for (int c = 0; c < 3; ++c)
                x[4 * p + c] = std::clamp(x[4 * p + c] - shift_of(p, c), 0.0, 1.0);
    }
    y = x;
    const std::vector<double> x_start = x; // feasible: FISTA must not end above it
    const int nblocks = (n + k_block - 1) / k_block;
    std::vector<double> block_dot(nblocks), block_change(nblocks);
    std::vector<char> block_crossed(nblocks, 0);
    // The default gauge (one sum over every pixel) takes one Newton step per sweep
    // from the previous λ, its sums fused into the gradient pass.
    const bool single_global
        = pb.albedo_constraints.size() == 1 && pb.albedo_constraints[0].pixels.empty();
    double lambda_previous = constrained ? lambda[0] : 0.0;
    std::vector<double> x_clamped(constrained ? size_t(n) * 4 : 0);
    double t = 1.0;
    for (int it = 0; it < max_iterations; ++it) {
        // (b) Gradient step from y (unprojected into x_new when the sums are constrained).
        if (constrained) {
            run_blocks(n, nthreads, [&](int b, int begin, int end) {
                double sum = 0, slope = 0;
                for (int p = begin; p < end; ++p) {
                    const double* yp = &y[4 * p];
                    double r[3], lap[4];
                    for (int c = 0; c < 3; ++c)
                        r[c] = pb.A[p][c] * yp[c] + pb.B[p][c] * yp[3] - pb.I[p][c];
                    laplacian_rows(
                        pb.laplacian_albedo, pb.laplacian_specular, fused, p, y.data(), lap);
                    double gk = 2.0 * lap[3];
                    for (int c = 0; c < 3; ++c) {
                        gk += 2.0 * r[c] * pb.B[p][c];
                        const double ga = 2.0 * r[c] * pb.A[p][c] + 2.0 * lap[c]
                            + 2.0 * pb.gamma2 * (yp[c] - previous[p][c]);
                        x_new[4 * p + c] = yp[c] - step * ga;
                        if (single_global) { // the sum at the previous sweep's λ
                            const double w = pb.albedo_constraints[0].weight[c];
                            const double a = x_new[4 * p + c] - lambda[0] * w;
                            sum += a >= 1 ? w : (a > 0 ? w * a : 0.0);
                            slope -= (a > 0 && a < 1) ? w * w : 0.0;
                        }
                    }
                    x_new[4 * p + 3] = yp[3] - step * gk;
                }
                block_dot[b] = sum, block_change[b] = slope;
            });
            bool projected = false;
            if (single_global) {
                // One Newton step from the previous λ: exact when no albedo crosses a
                // bound of the box between the two λ (checked in the next pass).
                double sum = 0, slope = 0;
                for (int b = 0; b < nblocks; ++b)
                    sum += block_dot[b], slope += block_change[b];
                const double f = sum - pb.albedo_constraints[0].target;
                lambda_previous = lambda[0];
                if (slope < 0) {
                    lambda[0] -= f / slope;
                    for (int c = 0; c < 3; ++c)
                        global_shift[c] = lambda[0] * pb.albedo_constraints[0].weight[c];
                    projected = true;
                }
            }
            if (!projected)
                for (size_t j = 0; j < pb.albedo_constraints.size(); ++j)
                    project_albedo_sum(pb.albedo_constraints[j], n, x_new, lambda[j], shift,
                        global_shift, nthreads);
            if (single_global && !projected)
                lambda_previous = lambda[0];
        }
        // (c) Projected gradient step from y (constrained: clamp after the shift, into
        // x_clamped, keeping x_new for a full projection if the Newton step crossed a
        // bound).
        auto clamp_pass = [&](int b, int begin, int end) {
            double dot = 0, change = 0;
            if (constrained) {
                bool crossed = false;
                for (int p = begin; p < end; ++p) {
                    for (int c = 0; c < 3; ++c) {
                        const double v = x_new[4 * p + c];
                        const double a = v - shift_of(p, c);
                        if (single_global) {
                            const double a0
                                = v - lambda_previous * pb.albedo_constraints[0].weight[c];
                            crossed = crossed || (a0 <= 0) != (a <= 0) || (a0 >= 1) != (a >= 1);
                        }
                        x_clamped[4 * p + c] = std::clamp(a, 0.0, 1.0);
                    }
                    x_clamped[4 * p + 3] = std::clamp(x_new[4 * p + 3], 0.0, 1.0);
                    for (int j = 0; j < 4; ++j) {
                        const size_t i = size_t(4) * p + j;
                        const double dx = x_clamped[i] - x[i];
                        dot += (y[i] - x_clamped[i]) * dx;
                        change = std::max(change, std::abs(dx));
                    }
                }
                block_dot[b] = dot;
                block_change[b] = change;
                block_crossed[b] = crossed;
                return;
            }
            for (int p = begin; p < end; ++p) {
                const double* yp = &y[4 * p];
                double r[3], lap[4];
                for (int c = 0; c < 3; ++c)
                    r[c] = pb.A[p][c] * yp[c] + pb.B[p][c] * yp[3] - pb.I[p][c];
                laplacian_rows(pb.laplacian_albedo, pb.laplacian_specular, fused, p, y.data(), lap);
                double gk = 2.0 * lap[3];
                for (int c = 0; c < 3; ++c) {
                    gk += 2.0 * r[c] * pb.B[p][c];
                    const double ga = 2.0 * r[c] * pb.A[p][c] + 2.0 * lap[c]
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
        };
        std::fill(block_crossed.begin(), block_crossed.end(), 0);
        run_blocks(n, nthreads, clamp_pass);
        if (single_global
            && std::any_of(block_crossed.begin(), block_crossed.end(), [](char c) { return c; })) {
            project_albedo_sum(
                pb.albedo_constraints[0], n, x_new, lambda[0], shift, global_shift, nthreads);
            lambda_previous = lambda[0]; // the exact λ: no crossing test needed
            run_blocks(n, nthreads, clamp_pass);
        }
        double dot = 0, change = 0;
        for (int b = 0; b < nblocks; ++b) {
            dot += block_dot[b];
            change = std::max(change, block_change[b]);
        }
        stats.iterations = it + 1;
        stats.last_change = change;
        // (d) Momentum, restarted when it points uphill (O'Donoghue–Candès gradient scheme).
        double beta;
        if (dot > 0) {
            t = 1.0;
            beta = 0.0;
        } else {
            const double t_next = 0.5 * (1.0 + std::sqrt(1.0 + 4.0 * t * t));
            beta = (t - 1.0) / t_next;
            t = t_next;
        }
        const std::vector<double>& x_next = constrained ? x_clamped : x_new;
        run_blocks(n, nthreads, [&](int, int begin, int end) {
            for (size_t i = size_t(begin) * 4; i < size_t(end) * 4; ++i) {
                y[i] = x_next[i] + beta * (x_next[i] - x[i]);
                x[i] = x_next[i];
            }
        });
        if (change <= tolerance) {
            stats.converged = true;
            break;
        }
    }
    // (e) FISTA is not monotone: keep the start if the last iterate is worse (so that
    // Algorithm 1 remains a descent method; rare, after few sweeps).
    const double f_end = objective_of(pb, previous, x),
                 f_start = objective_of(pb, previous, x_start);
    if (f_end > f_start)
        x = x_start;
    stats.objective = std::min(f_end, f_start);
    for (int p = 0; p < n; ++p) {
        for (int c = 0; c < 3; ++c)
            albedo[p][c] = x[4 * p + c];
        specular[p] = x[4 * p + 3];
    }
    return stats;
}

} // namespace dfx
