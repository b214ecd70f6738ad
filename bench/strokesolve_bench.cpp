// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve on ~50 000 stroke pixels (issue 3 target: ≤ 5 s on 2 cores):
// a sphere filling a 320×240 photo made with eq. 1 (two materials, specular, 1 %
// noise), sun given, and the same with sun=auto. Prints the median wall time of
// 3 repetitions, the stroke pixel count, Algorithm 1 iterations and FISTA sweeps.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "../tests/strokesolve/synthetic_scene.h"
#include "bench_util.h"
#include "stroke_solve.h"

using namespace strokesolve_test;

namespace {

// eq1_model: the settings that run the solve of before the sky visibility and the
// bootstrap (Cmodel=hemisphere: no rays; bootstrap=0), for the before/after figures.
dfx::StrokeSolveSettings
settings_for(bool sun_auto, bool eq1_model = false)
{
    dfx::StrokeSolveSettings o;
    if (eq1_model) {
        o.Cmodel = dfx::SkyModel::Hemisphere;
        o.bootstrap = 0;
    }
    if (sun_auto)
        o.sun = dfx::SunMode::Auto;
    else
        o.sundir = Truth().sundir;
    return o;
}

const Scene&
scene()
{
    static const Scene sc = [] {
        Shape s;
        s.kind = Shape::Sphere;
        s.centre = V3d(0, 0, -5);
        s.radius = 1.43; // ≈ 126 px radius at hfov 40°, 320 px wide: ≈ 50 000 pixels
        Truth t;
        t.k = { 0, 0.04, 0.02 };
        return make_scene(
            s, t, [](int, int, const V3d&, const V3d& P) { return P.x < 0 ? 1 : 2; }, 0.01, 3, 320,
            240, 40.0);
    }();
    return sc;
}

void
run_solve(benchmark::State& state, bool sun_auto, bool eq1_model = false)
{
    const Scene& sc = scene();
    const dfx::StrokeSolveSettings o = settings_for(sun_auto, eq1_model);
    dfx::StrokeSolveResult r;
    for (auto _ : state) {
        r = dfx::StrokeSolveResult();
        if (!dfx::stroke_solve(r, sc.photo, sc.proxy, sc.strokes, o, {}, 2)) {
            state.SkipWithError(r.geterror().c_str());
            return;
        }
    }
    state.counters["stroke_pixels"] = double(r.albedo.size());
    state.counters["iterations"] = r.iterations;
    state.counters["converged"] = r.converged ? 1 : 0;
}

void
BM_StrokeSolve_GivenSun(benchmark::State& state)
{
    run_solve(state, false);
}

void
BM_StrokeSolve_AutoSun(benchmark::State& state)
{
    run_solve(state, true);
}

void
BM_StrokeSolve_GivenSun_Eq1(benchmark::State& state)
{
    run_solve(state, false, true);
}

void
BM_StrokeSolve_AutoSun_Eq1(benchmark::State& state)
{
    run_solve(state, true, true);
}

BENCHMARK(BM_StrokeSolve_GivenSun_Eq1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(3)
    ->ReportAggregatesOnly(false);
BENCHMARK(BM_StrokeSolve_AutoSun_Eq1)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(3)
    ->ReportAggregatesOnly(false);
BENCHMARK(BM_StrokeSolve_GivenSun)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(3)
    ->ReportAggregatesOnly(false);
BENCHMARK(BM_StrokeSolve_AutoSun)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1)
    ->Repetitions(3)
    ->ReportAggregatesOnly(false);

} // namespace

int
main(int argc, char** argv)
{
    dfx_bench::MedianReporter reporter;
    dfx_bench::run_with_medians(argc, argv, reporter);
    const Scene& sc = scene();
    const double given = reporter.seconds("BM_StrokeSolve_GivenSun"),
                 autosun = reporter.seconds("BM_StrokeSolve_AutoSun");
    for (bool sun_auto : { false, true }) {
        dfx::StrokeSolveResult r;
        if (!dfx::stroke_solve(r, sc.photo, sc.proxy, sc.strokes, settings_for(sun_auto), {}, 2)) {
            std::printf("failed: %s\n", r.geterror().c_str());
            continue;
        }
        std::printf("\nMaterialStrokeSolve, %zu stroke pixels, 2 threads, %s:\n", r.albedo.size(),
            sun_auto ? "sun=auto" : "sun given");
        for (const auto& i : r.infos())
            std::printf("  %s\n", i.c_str());
        for (const auto& w : r.warnings())
            std::printf("  WARNING %s\n", w.c_str());
        if (sun_auto) {
            const double err
                = std::acos(std::min(1.0, r.sundir.dot(Truth().sundir))) * 180.0 / k_pi;
            std::printf("  sun=auto error vs the truth: %.4f deg (reported 95%% radius %.4f deg)\n",
                err, r.sun_uncertainty_degrees);
        }
    }
    if (given > 0)
        std::printf("  median wall time, sun given: %.3f s (target <= 5 s: %.2fx of it)\n", given,
            given / 5.0);
    if (autosun > 0)
        std::printf("  median wall time, sun=auto : %.3f s (target <= 5 s: %.2fx of it)\n", autosun,
            autosun / 5.0);
    return 0;
}
