// SPDX-License-Identifier: Apache-2.0
#include "sun_search.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include <Eigen/Dense>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <dfx/parallel.h>

#include <dfx/latlong.h>

using Imath::V3d;

namespace dfx {

namespace {

void
tangent_basis(const V3d& l, V3d& e1, V3d& e2)
{
    const V3d helper = std::abs(l.y) < 0.9 ? V3d(0, 1, 0) : V3d(1, 0, 0);
    e1 = helper.cross(l).normalized();
    e2 = l.cross(e1).normalized();
}

V3d
offset_direction(const V3d& l, const V3d& e1, const V3d& e2, double u, double v)
{
    return (l + u * e1 + v * e2).normalized();
}

double
angle_degrees(const V3d& a, const V3d& b)
{
    return std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * 180.0 / k_pi;
}

template <class F>
void
parallel_range(int n, int nthreads, F&& body)
{
    auto loop = [&] {
        tbb::parallel_for(tbb::blocked_range<int>(0, n), [&](const tbb::blocked_range<int>& r) {
            for (int i = r.begin(); i < r.end(); ++i)
                body(i);
        });
    };
    run_with_threads(nthreads, loop);
}

// R(l) from the per-material sums (xx, xy, yy and per channel xI, yI, II; 12 each).
double
residual_from_sums(const std::vector<double>& sums, int M)
{
    // Per channel, the sun-to-sky ratio f_c = E_c/L_c is shared by every material
    // (u = ρE/π, w = ρL/π): R_c(f) = Σ_m [Σ I² − (f·Σ xI + Σ yI)² / Σ (f x + y)²], each
    // material's ρ ≥ 0 in closed form; f by golden-section search on t = f/(1+f).
    double rss = 0;
    for (int c = 0; c < 3; ++c) {
        auto cost = [&](double t) {
            const double f = t / (1.0 - t);
            double r = 0;
            for (int m = 0; m < M; ++m) {
                const double* s = &sums[size_t(m) * 12];
                const double num = f * s[3 + c] + s[6 + c];
                const double den = f * f * s[0] + 2 * f * s[1] + s[2];
                r += s[9 + c] - (num > 0 && den > 0 ? num * num / den : 0.0);
            }
            return std::max(0.0, r);
        };
        double lo = 0.0, hi = 1.0 - 1e-9;
        const double g = 0.5 * (std::sqrt(5.0) - 1.0);
        double t1 = hi - g * (hi - lo), t2 = lo + g * (hi - lo);
        double f1 = cost(t1), f2 = cost(t2);
        for (int it = 0; it < 60; ++it) {
            if (f1 <= f2) {
                hi = t2, t2 = t1, f2 = f1;
                t1 = hi - g * (hi - lo);
                f1 = cost(t1);
            } else {
                lo = t1, t1 = t2, f1 = f2;
                t2 = lo + g * (hi - lo);
                f2 = cost(t2);
            }
        }
        rss += std::min({ f1, f2, cost(0.0) });
    }
    return rss;
}

// The stroke pixels grouped by material and quantised normal (≈ 4° cells of a
// lat-long grid on the sphere), with the sums that make the eq. 2 sums of a cell a
// function of l in closed form when the cell lies wholly on one side of the
// terminator: x = n·l for every pixel of a wholly lit cell (Σ x² = lᵀ(Σ n nᵀ) l,
// Σ x·y = l·Σ n y, Σ x·I = l·Σ n I), x = 0 for a wholly unlit one. Cells that straddle
// it (and shadow pixels, x = 0, folded into constants) are summed pixel by pixel.
struct NormalCell {
    int material = 0;
    V3d axis { 0, 0, 1 }; ///< mean normal (unit)
    double cos_radius = 1, sin_radius = 0; ///< the cone around `axis` holding every normal
    double nn[6] {}; ///< Σ n nᵀ (xx, xy, xz, yy, yz, zz)
    V3d ny { 0, 0, 0 }; ///< Σ n·y
    V3d nI[3]; ///< Σ n·I_c
    std::vector<int> pixels;
};

struct NormalBins {
    std::vector<NormalCell> cells;
    std::vector<double> constant; ///< per material: the l-independent sums (yy, yI, II)
};

NormalBins
build_normal_bins(const SunSearchInput& in)
{
    const int N = int(in.normal->size());
    const int M = std::max(1, in.nmaterials);
    NormalBins bins;
    bins.constant.assign(size_t(M) * 12, 0.0);
    const int rows = 45, cols = 90; // 4° cells
    std::map<long, int> cell_of;
    for (int p = 0; p < N; ++p) {
        const int m = (*in.material)[p];
        const double y = (*in.sky)[p];
        double* c = &bins.constant[size_t(m) * 12];
        c[2] += y * y;
        for (int ch = 0; ch < 3; ++ch) {
            const double I = (*in.photo)[p][ch];
            c[6 + ch] += y * I, c[9 + ch] += I * I;
        }
        if (!((*in.sun_visible)[p] > 0))
            continue; // x = 0 for any l
        const V3d& n = (*in.normal)[p];
        const int r
            = std::clamp(int((std::acos(std::clamp(n.y, -1.0, 1.0)) / k_pi) * rows), 0, rows - 1);
        const int q
            = std::clamp(int((std::atan2(n.z, n.x) / k_pi + 1.0) * 0.5 * cols), 0, cols - 1);
        const long key = (long(m) * rows + r) * cols + q;
        auto it = cell_of.find(key);
        if (it == cell_of.end()) {
            it = cell_of.emplace(key, int(bins.cells.size())).first;
            bins.cells.emplace_back();
            bins.cells.back().material = m;
        }
        NormalCell& cell = bins.cells[it->second];
        cell.pixels.push_back(p);
        cell.nn[0] += n.x * n.x, cell.nn[1] += n.x * n.y, cell.nn[2] += n.x * n.z;
        cell.nn[3] += n.y * n.y, cell.nn[4] += n.y * n.z, cell.nn[5] += n.z * n.z;
        cell.ny += n * y;
        for (int ch = 0; ch < 3; ++ch)
            cell.nI[ch] += n * (*in.photo)[p][ch];
    }
    for (NormalCell& cell : bins.cells) {
        V3d sum(0, 0, 0);
        for (int p : cell.pixels)
            sum += (*in.normal)[p];
        cell.axis = sum.length() > 1e-12 ? sum.normalized() : V3d(0, 0, 1);
        double min_cos = 1.0;
        for (int p : cell.pixels)
            min_cos = std::min(min_cos, cell.axis.dot((*in.normal)[p]));
        // A little wider than the farthest normal, for rounding.
        const double radius = std::acos(std::clamp(min_cos, -1.0, 1.0)) + 1e-9;
        cell.cos_radius = std::cos(radius), cell.sin_radius = std::sin(radius);
    }
    return bins;
}

// R(l) over all stroke pixels from the bins (equal to sun_residual(in, l) up to
// rounding).
double
binned_residual(const SunSearchInput& in, const NormalBins& bins, const V3d& l)
{
    const int M = std::max(1, in.nmaterials);
    std::vector<double> sums = bins.constant;
    for (const NormalCell& cell : bins.cells) {
        double* s = &sums[size_t(cell.material) * 12];
        // Angle between l and the axis vs the cone radius: wholly lit when
        // cos(angle + radius) > 0, wholly unlit when cos(angle − radius) ≤ 0.
        const double ca = std::clamp(cell.axis.dot(l), -1.0, 1.0), sa = std::sqrt(1.0 - ca * ca);
        const double cos_plus = ca * cell.cos_radius - sa * cell.sin_radius;
        const double cos_minus = ca * cell.cos_radius + sa * cell.sin_radius;
        if (cos_plus > 0 && ca > 0) {
            const double* q = cell.nn;
            s[0] += l.x * (q[0] * l.x + q[1] * l.y + q[2] * l.z)
                + l.y * (q[1] * l.x + q[3] * l.y + q[4] * l.z)
                + l.z * (q[2] * l.x + q[4] * l.y + q[5] * l.z);
            s[1] += l.dot(cell.ny);
            for (int c = 0; c < 3; ++c)
                s[3 + c] += l.dot(cell.nI[c]);
        } else if (cos_minus <= 0 && ca <= 0) {
            continue; // x = 0 on every pixel
        } else {
            for (int p : cell.pixels) {
                const double x = std::max(0.0, (*in.normal)[p].dot(l));
                if (x == 0)
                    continue;
                const double y = (*in.sky)[p];
                s[0] += x * x, s[1] += x * y;
                for (int c = 0; c < 3; ++c)
                    s[3 + c] += x * (*in.photo)[p][c];
            }
        }
    }
    return residual_from_sums(sums, M);
}

} // namespace

double
sun_residual(const SunSearchInput& in, const V3d& l, int stride)
{
    const int N = int(in.normal->size());
    const int M = std::max(1, in.nmaterials);
    // Per material: xx, xy, yy and per channel xi, yi, ii.
    std::vector<double> sums(size_t(M) * 12, 0.0);
    for (int p = 0; p < N; p += stride) {
        const double w = in.weight ? (*in.weight)[p] : 1.0;
        if (w == 0)
            continue;
        const double x = std::max(0.0, (*in.normal)[p].dot(l)) * (*in.sun_visible)[p];
        const double y = (*in.sky)[p];
        double* s = &sums[size_t((*in.material)[p]) * 12];
        s[0] += w * x * x, s[1] += w * x * y, s[2] += w * y * y;
        for (int c = 0; c < 3; ++c) {
            const double I = (*in.photo)[p][c];
            s[3 + c] += w * x * I, s[6 + c] += w * y * I, s[9 + c] += w * I * I;
        }
    }
    return residual_from_sums(sums, M);
}

double
sun_residual_binned(const SunSearchInput& in, const V3d& l)
{
    return binned_residual(in, build_normal_bins(in), l);
}

namespace {

// The normals must vary: the spread (covariance trace) of the lit stroke normals.
bool
normals_vary(const SunSearchInput& in, std::string& why)
{
    const int N = int(in.normal->size());
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    int lit = 0;
    for (int p = 0; p < N; ++p)
        if ((*in.sun_visible)[p] > 0) {
            mean += Eigen::Vector3d((*in.normal)[p].x, (*in.normal)[p].y, (*in.normal)[p].z);
            ++lit;
        }
    if (lit < 8) {
        why = "fewer than 8 sunlit (non-shadow) stroke pixels";
        return false;
    }
    mean /= lit;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int p = 0; p < N; ++p)
        if ((*in.sun_visible)[p] > 0) {
            const Eigen::Vector3d d
                = Eigen::Vector3d((*in.normal)[p].x, (*in.normal)[p].y, (*in.normal)[p].z) - mean;
            cov += d * d.transpose();
        }
    cov /= lit;
    if (cov.trace() < 1e-6) {
        why = "the stroke normals do not vary (a flat proxy under the strokes): the sun "
              "direction cannot be estimated; give sundir= or sun_azimuth=/sun_elevation=";
        return false;
    }
    return true;
}

// The residual on every pixel, from the normal-binned sums (O(cells) + the
// pixels of the cells on the terminator, instead of O(pixels)).
struct FullResidual {
    const SunSearchInput& in;
    NormalBins bins;
    double operator()(const V3d& d) const { return binned_residual(in, bins, d); }
};

// Step 1: the residual on a Fibonacci grid over the upper hemisphere (uniform
// in y = area-uniform), on a pixel subsample.
struct Grid {
    std::vector<V3d> directions;
    std::vector<double> rss;
    int stride = 1;
};

Grid
hemisphere_grid(const SunSearchInput& in, int nthreads)
{
    const int N = int(in.normal->size());
    const int grid_size = 1500;
    Grid g;
    g.stride = std::max(1, N / 3000);
    const double golden = k_pi * (3.0 - std::sqrt(5.0));
    g.directions.resize(grid_size);
    for (int i = 0; i < grid_size; ++i) {
        const double y = (i + 0.5) / grid_size, r = std::sqrt(std::max(0.0, 1.0 - y * y));
        g.directions[i] = V3d(r * std::cos(golden * i), y, r * std::sin(golden * i));
    }
    g.rss.resize(grid_size);
    parallel_range(grid_size, nthreads,
        [&](int i) { g.rss[i] = sun_residual(in, g.directions[i], g.stride); });
    return g;
}

// Step 2: pattern search from one start, coarse to fine: on the grid's pixel
// subsample while the step is above 0.1° (where the subsample's optimum is as
// good as the full one's), then on all pixels down to 1e-5°.
void
pattern_search(const SunSearchInput& in, const FullResidual& full_residual, int stride, V3d& l,
    double& f, int& evals)
{
    int current_stride = stride;
    f = current_stride > 1 ? sun_residual(in, l, current_stride) : full_residual(l);
    evals = 1;
    double step = 4.0 * k_pi / 180.0;
    while (step > 1e-5 * k_pi / 180.0) {
        if (current_stride > 1 && step < 0.1 * k_pi / 180.0) {
            current_stride = 1;
            f = full_residual(l);
            ++evals;
        }
        V3d e1, e2;
        tangent_basis(l, e1, e2);
        bool moved = false;
        static const double dirs[8][2] = { { 1, 0 }, { -1, 0 }, { 0, 1 }, { 0, -1 }, { 1, 1 },
            { 1, -1 }, { -1, 1 }, { -1, -1 } };
        for (const auto& d : dirs) {
            V3d c = offset_direction(l, e1, e2, step * d[0], step * d[1]);
            if (c.y < 0) { // stay in the upper hemisphere
                c.y = 0;
                if (c.length() < 1e-9)
                    continue;
                c.normalize();
            }
            const double fc
                = current_stride > 1 ? sun_residual(in, c, current_stride) : full_residual(c);
            ++evals;
            if (fc < f) {
                f = fc;
                l = c;
                moved = true;
                break;
            }
        }
        if (!moved)
            step *= 0.5;
    }
}

// Step 3: the radius (degrees) of the 95 % region of the 2-parameter fit
// around the best direction l of residual rss.
double
uncertainty_radius(const SunSearchInput& in, const FullResidual& full_residual, const Grid& grid,
    const V3d& l, double rss, int& evaluations)
{
    const int N = int(in.normal->size());
    const int dof = 3 * N - 6 * std::max(1, in.nmaterials) - 2;
    // σ̂² from the residual, floored at (1e-4·RMS pixel value)² so that a noise-free
    // photo (float rounding only) still reports directions it cannot tell apart.
    double mean_square = 0;
    for (int p = 0; p < N; ++p)
        for (int c = 0; c < 3; ++c)
            mean_square += (*in.photo)[p][c] * (*in.photo)[p][c];
    mean_square /= 3.0 * N;
    const double sigma2 = std::max(rss / std::max(1, dof), 1e-8 * mean_square);
    const double tolerance = 5.991 * sigma2; // χ²₂(0.95)
    V3d e1, e2;
    tangent_basis(l, e1, e2);
    const double h = 0.2 * k_pi / 180.0;
    auto f_at
        = [&](double u, double v) { return full_residual(offset_direction(l, e1, e2, u, v)); };
    const double fuu = (f_at(h, 0) - 2 * rss + f_at(-h, 0)) / (h * h);
    const double fvv = (f_at(0, h) - 2 * rss + f_at(0, -h)) / (h * h);
    const double fuv = (f_at(h, h) - f_at(h, -h) - f_at(-h, h) + f_at(-h, -h)) / (4 * h * h);
    evaluations += 8;
    Eigen::Matrix2d hessian;
    hessian << fuu, fuv, fuv, fvv;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(hessian);
    const double lambda_min = eigen.eigenvalues()(0);
    double radius = 90.0;
    if (lambda_min > 0)
        radius = std::min(90.0, std::sqrt(2.0 * tolerance / lambda_min) * 180.0 / k_pi);
    // The quadratic model is least reliable along the flattest direction (finite
    // differences lose it to rounding), so walk that great circle directly, doubling
    // the angle, and keep the largest angle still inside the tolerance.
    {
        const Eigen::Vector2d flat = eigen.eigenvectors().col(0);
        double within = 0;
        for (double sign : { 1.0, -1.0 }) {
            for (double angle = std::max(0.01, 0.5 * radius); angle <= 90.0; angle *= 2.0) {
                const double t = std::tan(angle * k_pi / 180.0);
                const double f = f_at(sign * t * flat(0), sign * t * flat(1));
                ++evaluations;
                if (f > rss + tolerance)
                    break;
                within = std::max(within, angle);
            }
        }
        radius = std::max(radius, std::min(90.0, within));
    }
    // Any grid direction (subsample residual) within the tolerance widens it.
    const double rss_sub = sun_residual(in, l, grid.stride);
    const double tol_sub = tolerance * double((N + grid.stride - 1) / grid.stride) / N;
    for (size_t i = 0; i < grid.directions.size(); ++i)
        if (grid.rss[i] <= rss_sub + tol_sub)
            radius = std::max(radius, angle_degrees(grid.directions[i], l));
    return radius;
}

} // namespace

std::vector<V3d>
bootstrap_sun_directions(const SunSearchInput& in, const V3d& start,
    const std::vector<std::vector<double>>& weights, int nthreads)
{
    const int N = int(in.normal->size());
    const int stride = std::max(1, N / 3000);
    std::vector<V3d> out(weights.size(), start);
    parallel_range(int(weights.size()), nthreads, [&](int b) {
        SunSearchInput wi = in;
        wi.weight = &weights[size_t(b)];
        V3d l = start;
        double f = sun_residual(wi, l, stride);
        double step = 4.0 * k_pi / 180.0;
        static const double dirs[8][2] = { { 1, 0 }, { -1, 0 }, { 0, 1 }, { 0, -1 }, { 1, 1 },
            { 1, -1 }, { -1, 1 }, { -1, -1 } };
        while (step > 0.002 * k_pi / 180.0) {
            V3d e1, e2;
            tangent_basis(l, e1, e2);
            bool moved = false;
            for (const auto& d : dirs) {
                V3d c = offset_direction(l, e1, e2, step * d[0], step * d[1]);
                if (c.y < 0)
                    continue;
                const double fc = sun_residual(wi, c, stride);
                if (fc < f) {
                    f = fc, l = c, moved = true;
                    break;
                }
            }
            if (!moved)
                step *= 0.5;
        }
        out[size_t(b)] = l;
    });
    return out;
}

bool
estimate_sun_direction(
    const SunSearchInput& in, SunSearchResult& out, std::string& why, int nthreads)
{
    const int N = int(in.normal->size());
    if (N < 8) {
        why = "too few stroke pixels to estimate the sun direction";
        return false;
    }
    if (!normals_vary(in, why))
        return false;
    const FullResidual full_residual { in, build_normal_bins(in) };

    // 1. The grid.
    const Grid grid = hemisphere_grid(in, nthreads);
    const int grid_size = int(grid.directions.size());
    int evaluations = grid_size;

    // 2. Pattern search from the best few grid points.
    std::vector<int> order(grid_size);
    for (int i = 0; i < grid_size; ++i)
        order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return grid.rss[a] < grid.rss[b] || (grid.rss[a] == grid.rss[b] && a < b);
    });
    const int starts = 4;
    std::vector<V3d> start_best(starts);
    std::vector<double> start_rss(starts);
    std::vector<int> start_evals(starts, 0);
    parallel_range(starts, nthreads, [&](int s) {
        start_best[s] = grid.directions[order[s]];
        pattern_search(in, full_residual, grid.stride, start_best[s], start_rss[s], start_evals[s]);
    });
    int best = 0;
    for (int s = 0; s < starts; ++s) {
        evaluations += start_evals[s];
        if (start_rss[s] < start_rss[best])
            best = s;
    }
    const V3d l = start_best[best];
    const double rss = start_rss[best];

    // 3. Uncertainty.
    const double radius = uncertainty_radius(in, full_residual, grid, l, rss, evaluations);

    out.direction = l;
    out.elevation_degrees = std::asin(std::clamp(l.y, -1.0, 1.0)) * 180.0 / k_pi;
    out.azimuth_degrees = std::atan2(l.x, -l.z) * 180.0 / k_pi;
    out.uncertainty_degrees = radius;
    out.rms = std::sqrt(rss / (3.0 * N));
    out.evaluations = evaluations;
    out.on_horizon = out.elevation_degrees < 0.5;
    return true;
}

} // namespace dfx
