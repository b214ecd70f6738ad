// SPDX-License-Identifier: Apache-2.0
// ProxyGeometry benchmark (figures, never pass/fail): the PROXY image at
// 3840×2160 for each shape, placed to cover a large part of the frame with a
// long silhouette. Google Benchmark, 3 repetitions, the median is the figure.
#include <benchmark/benchmark.h>

#include <dfx/camera.h>

#include "proxy_geometry.h"

namespace {

void
run(benchmark::State& state, std::initializer_list<std::pair<const char*, const char*>> values)
{
    static dfx::ProxyGeometryOp op;
    dfx::Params params(&op.decl());
    for (const auto& [k, v] : values)
        params.set(k, v);
    dfx::ProxySettings settings;
    dfx::proxy_params().parse(params, settings);
    const dfx::Camera cam = dfx::make_camera(3840, 2160, 40.0, nullptr, 0, 0);
    dfx::ProxyShape shape;
    std::string why;
    if (!dfx::proxy_shape_from_settings(cam, settings, shape, &why)) {
        state.SkipWithError(why.c_str());
        return;
    }
    for (auto _ : state) {
        OIIO::ImageBuf dst;
        dfx::render_proxy(dst, cam, shape, 8);
        benchmark::DoNotOptimize(dst.localpixels());
    }
    state.counters["Mpixel/s"] = benchmark::Counter(
        3840.0 * 2160.0 * state.iterations() / 1e6, benchmark::Counter::kIsRate);
}

void
BM_Plane(benchmark::State& s)
{
    run(s, { { "shape", "plane" }, { "tilt", "70" } });
}
void
BM_Sphere(benchmark::State& s)
{
    run(s, { { "shape", "sphere" }, { "radius", "900" } });
}
void
BM_Cylinder(benchmark::State& s)
{
    run(s,
        { { "shape", "cylinder" }, { "p0", "300,1900" }, { "p1", "3500,300" },
            { "radius", "700" } });
}
void
BM_Spindle(benchmark::State& s)
{
    run(s,
        { { "shape", "spindle" }, { "p0", "300,1900" }, { "p1", "3500,300" },
            { "radius", "700" } });
}

} // namespace

BENCHMARK(BM_Plane)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);
BENCHMARK(BM_Sphere)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);
BENCHMARK(BM_Cylinder)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);
BENCHMARK(BM_Spindle)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1)->Repetitions(3);
BENCHMARK_MAIN();
