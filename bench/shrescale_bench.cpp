// SPDX-License-Identifier: Apache-2.0
// SHRescale benchmark (figures, never pass/fail): SH projection of a 4096×2048
// float RGB panorama against one plain read pass over the same pixels (a
// parallel sum of every value, same threads), in the same run. The issue's
// target is projection ≤ 3× the read pass, with the sun + sky split on (the
// operator's default: mean luminance and a per-row luminance bound folded into
// the projection pass, then only the rows that can hold a light are revisited).
// Printed: Google Benchmark rows, then medians of 7 interleaved repetitions of
// read pass, pure SH9 projection and split projection, and their ratios.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include <benchmark/benchmark.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/parallel.h>

#include "sh_rescale.h"

using OIIO::ImageBuf;

namespace {

const ImageBuf&
panorama()
{
    // The sample sunset map resampled to 4096×2048 (real HDR content).
    static const ImageBuf big = [] {
        ImageBuf src(std::string(DFX_BENCH_SOURCE_DIR) + "/samples/panoramas/sunset.exr");
        src.read(0, 0, true, OIIO::TypeFloat);
        return OIIO::ImageBufAlgo::resize(
            src, "triangle", 0, OIIO::ROI(0, 4096, 0, 2048, 0, 1, 0, 3));
    }();
    return big;
}

double
read_pass(const ImageBuf& pano)
{
    const int W = pano.spec().width, H = pano.spec().height, nch = pano.spec().nchannels;
    const float* p = static_cast<const float*>(pano.localpixels());
    std::vector<double> rows(H);
    OIIO::parallel_for(int64_t(0), int64_t(H), [&](int64_t i) {
        const float* row = p + size_t(i) * W * nch;
        double s0 = 0, s1 = 0, s2 = 0;
        for (int j = 0; j < W; ++j)
            s0 += row[j * nch], s1 += row[j * nch + 1], s2 += row[j * nch + 2];
        rows[i] = s0 + s1 + s2;
    });
    double total = 0;
    for (double r : rows)
        total += r;
    return total;
}

double
project(const ImageBuf& pano)
{
    dfx::ShProjection out;
    std::string why;
    dfx::sh_project(pano, out, &why);
    return out.coeffs[0].x;
}

// The operator's defaults (light_threshold 5, light_cluster 6°, max_lights 256).
dfx::LightExtraction
defaults()
{
    dfx::LightExtraction e;
    e.threshold = 5;
    e.cluster_degrees = 6;
    e.max_lights = 256;
    return e;
}

size_t g_lights = 0;
long g_light_texels = 0;

double
project_split(const ImageBuf& pano)
{
    dfx::ShProjection out;
    std::string why;
    dfx::sh_project(pano, out, &why, Imath::V3d(0, 1, 0), 0, 0, defaults());
    g_lights = out.lights.size();
    g_light_texels = out.light_texels;
    return out.residual[0].x;
}

void
BM_ReadPass(benchmark::State& state)
{
    const ImageBuf& pano = panorama();
    for (auto _ : state)
        benchmark::DoNotOptimize(read_pass(pano));
    state.counters["Mtexel/s"] = benchmark::Counter(
        4096.0 * 2048.0 * state.iterations() / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadPass)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_ShProject(benchmark::State& state)
{
    const ImageBuf& pano = panorama();
    for (auto _ : state)
        benchmark::DoNotOptimize(project(pano));
    state.counters["Mtexel/s"] = benchmark::Counter(
        4096.0 * 2048.0 * state.iterations() / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ShProject)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_ShProjectSplit(benchmark::State& state)
{
    const ImageBuf& pano = panorama();
    for (auto _ : state)
        benchmark::DoNotOptimize(project_split(pano));
    state.counters["Mtexel/s"] = benchmark::Counter(
        4096.0 * 2048.0 * state.iterations() / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ShProjectSplit)->Unit(benchmark::kMillisecond)->UseRealTime();

double
seconds(double (*f)(const ImageBuf&))
{
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(f(panorama()));
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

} // namespace

int
main(int argc, char** argv)
{
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    std::vector<double> read, sh, split;
    for (int rep = 0; rep < 7; ++rep) { // interleaved, so load changes hit all three
        read.push_back(seconds(read_pass));
        sh.push_back(seconds(project));
        split.push_back(seconds(project_split));
    }
    std::sort(read.begin(), read.end());
    std::sort(sh.begin(), sh.end());
    std::sort(split.begin(), split.end());
    std::printf("4096x2048 RGB float, %d threads: read pass median %.1f ms, SH projection "
                "median %.1f ms (ratio %.2f), with the sun + sky split median %.1f ms (ratio "
                "%.2f; %zu lights from %ld texels) (target <= 3)\n",
        OIIO::get_int_attribute("threads"), 1e3 * read[3], 1e3 * sh[3], sh[3] / read[3],
        1e3 * split[3], split[3] / read[3], g_lights, g_light_texels);
    return 0;
}
