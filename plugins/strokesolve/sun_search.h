// SPDX-License-Identifier: Apache-2.0
// `sun=auto` (beyond the paper, docs/design.md §6.4): the sun direction l that
// minimises the residual of the diffuse model (paper eq. 2) over the upper hemisphere,
//
//   R(l) = Σ_m Σ_c min_{u,w ≥ 0} Σ_{p ∈ m} (u·max(n_p·l,0)·s_p + w·C_p − I_pc)²
//
// (u = a·E/π and w = a·L/π per material m and channel c, solved in closed form).
// Search: a Fibonacci grid over the hemisphere on a subsample of the strokes, then a
// shrinking pattern search from the best grid points, on the subsample down to 0.1°
// steps and on all stroke pixels below.
// Uncertainty: the 95 % confidence radius of the 2-parameter fit,
//   ΔR ≤ χ²₂(0.95)·σ̂² = 5.991·R_min/(3N − dof),
// from the Hessian of R at the optimum (largest semi-axis of the ellipse), or the
// largest angle to any evaluated direction inside that tolerance, whichever is larger.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>

namespace dfx {

struct SunSearchInput {
    const std::vector<Imath::V3d>* normal = nullptr;
    const std::vector<double>* sun_visible = nullptr;
    const std::vector<double>* sky = nullptr;
    const std::vector<std::array<double, 3>>* photo = nullptr;
    const std::vector<int>* material = nullptr;
    int nmaterials = 0;
    /// Per-pixel weights (a bootstrap resample's multiplicities); null = 1. Only
    /// sun_residual() reads them (the binned residual is unweighted).
    const std::vector<double>* weight = nullptr;
};

struct SunSearchResult {
    Imath::V3d direction { 0, 1, 0 };
    double azimuth_degrees = 0, elevation_degrees = 90;
    double uncertainty_degrees = 0;
    double rms = 0; ///< sqrt(R_min / 3N)
    int evaluations = 0;
    bool on_horizon = false;
};

/// The residual R(l) of eq. 2 (above), for tests.
double sun_residual(const SunSearchInput& in, const Imath::V3d& l, int stride = 1);

/// The same R(l) over all pixels from normal-binned sums (what the search uses for
/// its full-pixel evaluations), for tests.
double sun_residual_binned(const SunSearchInput& in, const Imath::V3d& l);

/// The bootstrap over strokes: for each resample b (`weights[b]`, a multiplicity per
/// pixel), a local pattern search from `start` on the weighted residual (on the
/// search's pixel subsample); returns the directions found.
std::vector<Imath::V3d> bootstrap_sun_directions(const SunSearchInput& in, const Imath::V3d& start,
    const std::vector<std::vector<double>>& weights, int nthreads = 0);

bool estimate_sun_direction(
    const SunSearchInput& in, SunSearchResult& out, std::string& why, int nthreads = 0);

} // namespace dfx
