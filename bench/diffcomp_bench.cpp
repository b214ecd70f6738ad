// SPDX-License-Identifier: Apache-2.0
// DifferentialComposite on 3840×2160 float RGBA in memory, against the memory
// bandwidth bound: a plain two-thread loop doing the same reads (I, I_aug,
// I_naug: 4 floats each, M: 1 float) and writes (4 floats) per pixel, measured
// in the same run. Target: within 2× of the bound.
#include <thread>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>

#include "bench_util.h"
#include "differential_composite.h"

using OIIO::ImageBuf;

namespace {

constexpr int k_width = 3840, k_height = 2160, k_channels = 4;

struct Images {
    ImageBuf I, aug, naug, M, dst;
    Images()
    {
        OIIO::ImageSpec rgba(k_width, k_height, k_channels, OIIO::TypeFloat);
        OIIO::ImageSpec mono(k_width, k_height, 1, OIIO::TypeFloat);
        I.reset(rgba);
        aug.reset(rgba);
        naug.reset(rgba);
        M.reset(mono);
        OIIO::ImageBufAlgo::noise(I, "uniform", 0, 1, false, 1);
        OIIO::ImageBufAlgo::noise(aug, "uniform", 0, 1, false, 2);
        OIIO::ImageBufAlgo::noise(naug, "uniform", 0, 1, false, 3);
        OIIO::ImageBufAlgo::noise(M, "uniform", 0, 1, false, 4);
        dst.reset(rgba);
    }
};

Images&
images()
{
    static Images s;
    return s;
}

void
BM_DiffComp(benchmark::State& state)
{
    Images& im = images();
    for (auto _ : state) {
        dfx::differential_composite(im.dst, im.I, im.aug, im.naug, im.M, {}, {}, 2);
        benchmark::DoNotOptimize(im.dst.localpixels());
    }
    state.counters["Mpixel/s"] = benchmark::Counter(
        double(k_width) * k_height / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

void
BM_BandwidthBound(benchmark::State& state)
{
    Images& im = images();
    const float* I = static_cast<const float*>(im.I.localpixels());
    const float* A = static_cast<const float*>(im.aug.localpixels());
    const float* N = static_cast<const float*>(im.naug.localpixels());
    const float* M = static_cast<const float*>(im.M.localpixels());
    float* D = static_cast<float*>(im.dst.localpixels());
    const size_t npixels = size_t(k_width) * k_height;
    auto work = [&](size_t begin, size_t end) {
        for (size_t p = begin; p < end; ++p) {
            const float m = M[p];
            for (int c = 0; c < k_channels; ++c) {
                const size_t i = p * k_channels + c;
                D[i] = I[i] + A[i] + N[i] + m; // same reads and writes, trivial maths
            }
        }
    };
    for (auto _ : state) {
        std::thread t0(work, 0, npixels / 2), t1(work, npixels / 2, npixels);
        t0.join();
        t1.join();
        benchmark::DoNotOptimize(D);
    }
    state.counters["Mpixel/s"]
        = benchmark::Counter(double(npixels) / 1e6, benchmark::Counter::kIsIterationInvariantRate);
}

} // namespace

BENCHMARK(BM_DiffComp)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(7)
    ->ReportAggregatesOnly(true)
    ->UseRealTime();
BENCHMARK(BM_BandwidthBound)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(7)
    ->ReportAggregatesOnly(true)
    ->UseRealTime();

int
main(int argc, char** argv)
{
    dfx_bench::MedianReporter reporter;
    dfx_bench::run_with_medians(argc, argv, reporter);
    const double ours = reporter.seconds("BM_DiffComp"),
                 bound = reporter.seconds("BM_BandwidthBound");
    if (ours > 0 && bound > 0)
        std::printf("\nDifferentialComposite 3840x2160 RGBA float, 2 threads: %.1f ms median "
                    "(%.0f Mpixel/s); bandwidth-bound loop %.1f ms (%.0f Mpixel/s); "
                    "ratio ours/bound = %.2fx (target <= 2x)\n",
            ours * 1e3, k_width * double(k_height) / ours / 1e6, bound * 1e3,
            k_width * double(k_height) / bound / 1e6, ours / bound);
    return 0;
}
