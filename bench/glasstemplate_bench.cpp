// SPDX-License-Identifier: Apache-2.0
// GlassTemplate on a 1920×1080 template with about 2 000 grey-region droplets
// (issue 6: target ≤ 30 s on 2 cores). Figures, never pass/fail.
//
//   build-x/bin/bench_glasstemplate --benchmark_repetitions=3
//   --benchmark_report_aggregates_only=true
//
// Template: black (fog) left third, grey middle third, white right third;
// defaults (density 0.45, radius 2–14 px → π·E[r²] ≈ 155 px², so ≈ 2 000
// droplets over 691 200 grey pixels), fog blur 41 px, 3×3 samples.
#include <benchmark/benchmark.h>

#include <OpenImageIO/imagebufalgo.h>

#include "glass_template.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {

constexpr int W = 1920, H = 1080;

const ImageBuf&
bench_template()
{
    static const ImageBuf t = [] {
        ImageBuf b(ImageSpec(W, H, 1, OIIO::TypeFloat));
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const float v = x < W / 3 ? 0.0f : (x < 2 * W / 3 ? 0.5f : 1.0f);
                b.setpixel(x, y, &v, 1);
            }
        return b;
    }();
    return t;
}

const ImageBuf&
bench_background()
{
    static const ImageBuf b = [] {
        ImageBuf g(ImageSpec(W, H, 3, OIIO::TypeFloat));
        const float top[3] = { 0.05f, 0.08f, 0.2f }, bottom[3] = { 0.4f, 0.3f, 0.2f };
        OIIO::ImageBufAlgo::fill(g, top, bottom);
        ImageBuf n(ImageSpec(W, H, 3, OIIO::TypeFloat));
        OIIO::ImageBufAlgo::noise(n, "gaussian", 0.0f, 0.05f, false, 3);
        return OIIO::ImageBufAlgo::add(g, n);
    }();
    return b;
}

void
BM_GlassTemplate_1080p(benchmark::State& state)
{
    const int threads = int(state.range(0));
    const dfx::GlassTemplateSettings settings; // the declared defaults
    dfx::GlassTemplateReport report;
    for (auto _ : state) {
        dfx::GlassTemplateResult r;
        if (!dfx::glass_template(r, bench_template(), bench_background(), settings, {}, threads))
            state.SkipWithError(r.geterror().c_str());
        report = r.report;
        benchmark::DoNotOptimize(r.final_image.localpixels());
    }
    state.counters["droplets"] = double(report.droplets_placed);
    state.counters["grey_px"] = double(report.grey_pixels);
    state.counters["Mpixel/s"] = benchmark::Counter(
        double(W) * H, benchmark::Counter::kIsIterationInvariantRate, benchmark::Counter::kIs1000);
}
BENCHMARK(BM_GlassTemplate_1080p)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

} // namespace

BENCHMARK_MAIN();
