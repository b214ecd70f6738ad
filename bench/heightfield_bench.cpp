// SPDX-License-Identifier: Apache-2.0
// Droplet geometry benchmarks (issue 4): figures and ratios, never pass/fail.
//
//  1. Exact EDT of a 3840x2160 stroke image, and scipy.ndimage.distance_transform_edt
//     on the same image in the same run (/usr/bin/python3, timed inside Python).
//  2. 500 resting droplets of radius 20-60 px: height field, meshing, smoothing to level 2.
//  3. 1000 hanging droplets (m = 32, n = 16): generation, and smoothing to level 2.
//
// Run: build/bin/bench_heightfield  [--benchmark_repetitions=5]  (prints the
// summary table with medians at the end; DFX_BENCH_NO_SCIPY=1 skips scipy).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>

#include <sys/resource.h>

#include <tbb/parallel_for.h>

#include <dfx/proxy_surface.h>

#include "edt.h"
#include "hanging_mesh.h"
#include "resting_mesh.h"
#include "stroke_to_heightfield.h"
#include "subdivision.h"

namespace {

struct StrokeImage {
    int width = 0, height = 0;
    std::vector<uint8_t> mask;
};

// One disc per cell of a grid, radius uniform in [r_min, r_max], jittered.
StrokeImage
disc_grid(int width, int height, int columns, int rows, double r_min, double r_max, unsigned seed)
{
    StrokeImage img { width, height, std::vector<uint8_t>(size_t(width) * height, 0) };
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const double cw = double(width) / columns, ch = double(height) / rows;
    for (int j = 0; j < rows; ++j)
        for (int i = 0; i < columns; ++i) {
            const double r = r_min + (r_max - r_min) * unit(rng);
            const double slack_x = std::max(0.0, 0.5 * cw - r - 2),
                         slack_y = std::max(0.0, 0.5 * ch - r - 2);
            const double cx = (i + 0.5) * cw + (2 * unit(rng) - 1) * slack_x;
            const double cy = (j + 0.5) * ch + (2 * unit(rng) - 1) * slack_y;
            for (int y = std::max(0, int(cy - r - 1)); y <= std::min(height - 1, int(cy + r + 1));
                 ++y)
                for (int x = std::max(0, int(cx - r - 1));
                     x <= std::min(width - 1, int(cx + r + 1)); ++x) {
                    const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
                    if (dx * dx + dy * dy <= r * r)
                        img.mask[size_t(y) * width + x] = 1;
                }
        }
    return img;
}

const StrokeImage&
edt_image()
{
    // 3840x2160: 24x14 discs of radius 20-60 px plus the same again of 4-15 px.
    static const StrokeImage img = [] {
        StrokeImage a = disc_grid(3840, 2160, 24, 14, 20, 60, 1);
        const StrokeImage b = disc_grid(3840, 2160, 48, 27, 4, 15, 2);
        for (size_t k = 0; k < a.mask.size(); ++k)
            a.mask[k] |= b.mask[k];
        return a;
    }();
    return img;
}

OIIO::ImageBuf
as_image(const StrokeImage& img)
{
    OIIO::ImageBuf buf(OIIO::ImageSpec(img.width, img.height, 1, OIIO::TypeFloat));
    std::vector<float> v(img.mask.begin(), img.mask.end());
    buf.set_pixels(buf.roi(), OIIO::TypeFloat, v.data());
    return buf;
}

// A plane facing the camera at 0.5 m (hfov 40 deg).
OIIO::ImageBuf
front_proxy(int w, int h)
{
    const dfx::Camera cam = dfx::make_camera(w, h, 40.0, nullptr, 0, 0);
    OIIO::ImageSpec spec(w, h, 7, OIIO::TypeFloat);
    spec.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    dfx::set_camera_metadata(spec, 40.0, 0, 0);
    OIIO::ImageBuf buf(spec);
    std::vector<float> v(size_t(w) * h * 7);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const Imath::V3d d = cam.ray_direction(x + 0.5, y + 0.5);
            const Imath::V3d p = (0.5 / -d.z) * d;
            float* px = &v[(size_t(y) * w + x) * 7];
            px[0] = 0, px[1] = 0, px[2] = 1;
            px[3] = float(p.x), px[4] = float(p.y), px[5] = float(p.z), px[6] = 1;
        }
    buf.set_pixels(buf.roi(), OIIO::TypeFloat, v.data());
    return buf;
}

struct RestingScene {
    OIIO::ImageBuf strokes, heightfield, proxy_image;
    dfx::ProxySurface proxy;
};

RestingScene&
resting_scene()
{
    // 500 droplets: a 25x20 grid on 4000x2600 (cells 160x130 px), radius 20-60 px.
    static RestingScene scene = [] {
        RestingScene s;
        s.strokes = as_image(disc_grid(4000, 2600, 25, 20, 20, 60, 3));
        s.heightfield = dfx::stroke_to_heightfield(s.strokes).heightfield;
        s.proxy_image = front_proxy(4000, 2600);
        std::string why;
        s.proxy.init(s.proxy_image, &why);
        return s;
    }();
    return scene;
}

void
smooth_all(const dfx::MeshList& in, dfx::MeshList& out, int level)
{
    out.assign(in.size(), dfx::TriangleMesh());
    tbb::parallel_for(size_t(0), in.size(), [&](size_t k) {
        dfx::subdivide_mesh(in[k], level, dfx::SubdivisionScheme::Loop, out[k], nullptr);
    });
}

dfx::MeshList
hanging_meshes(int count)
{
    dfx::MeshList meshes(static_cast<size_t>(count), dfx::TriangleMesh());
    tbb::parallel_for(0, count, [&](int k) {
        const Imath::V3d attach(0.001 * (k % 40), -0.001 * (k / 40), -0.5);
        dfx::build_hanging_mesh(
            attach, 0.0008, 1.0 + (k % 11) / 10.0, 32, 16, meshes[size_t(k)], nullptr);
    });
    return meshes;
}

// ---------------------------------------------------------------------------

void
BM_Edt3840x2160(benchmark::State& state)
{
    const StrokeImage& img = edt_image();
    std::vector<double> squared;
    for (auto _ : state) {
        dfx::squared_distance_transform(
            img.mask.data(), img.width, img.height, squared, int(state.range(0)));
        benchmark::DoNotOptimize(squared.data());
    }
    state.counters["Mpix/s"] = benchmark::Counter(
        double(img.width) * img.height * state.iterations() / 1e6, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Edt3840x2160)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_Heightfield3840x2160(benchmark::State& state)
{
    const OIIO::ImageBuf strokes = as_image(edt_image());
    for (auto _ : state) {
        dfx::HeightfieldResult hf = dfx::stroke_to_heightfield(strokes, {}, {}, 2);
        benchmark::DoNotOptimize(hf.heightfield.localpixels());
    }
}
BENCHMARK(BM_Heightfield3840x2160)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_Resting500Mesh(benchmark::State& state)
{
    RestingScene& s = resting_scene();
    size_t triangles = 0;
    for (auto _ : state) {
        dfx::RestingResult resting;
        dfx::build_resting_meshes(resting, s.proxy, s.heightfield, {}, 2);
        const dfx::MeshList& meshes = resting.meshes;
        triangles = 0;
        for (const auto& m : meshes)
            triangles += m.triangles.size();
        state.counters["droplets"] = double(meshes.size());
    }
    state.counters["triangles"] = double(triangles);
}
BENCHMARK(BM_Resting500Mesh)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_Resting500MeshAndSmoothL2(benchmark::State& state)
{
    RestingScene& s = resting_scene();
    size_t triangles = 0;
    for (auto _ : state) {
        dfx::MeshList smoothed;
        dfx::RestingResult resting;
        dfx::build_resting_meshes(resting, s.proxy, s.heightfield, {}, 2);
        smooth_all(resting.meshes, smoothed, 2);
        triangles = 0;
        for (const auto& m : smoothed)
            triangles += m.triangles.size();
    }
    state.counters["triangles"] = double(triangles);
}
BENCHMARK(BM_Resting500MeshAndSmoothL2)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_Hanging1000(benchmark::State& state)
{
    for (auto _ : state) {
        dfx::MeshList meshes = hanging_meshes(1000);
        benchmark::DoNotOptimize(meshes.data());
    }
}
BENCHMARK(BM_Hanging1000)->Unit(benchmark::kMillisecond)->UseRealTime();

void
BM_Hanging1000SmoothL2(benchmark::State& state)
{
    const dfx::MeshList meshes = hanging_meshes(1000);
    size_t triangles = 0;
    for (auto _ : state) {
        dfx::MeshList smoothed;
        smooth_all(meshes, smoothed, 2);
        triangles = 0;
        for (const auto& m : smoothed)
            triangles += m.triangles.size();
    }
    state.counters["triangles"] = double(triangles);
}
BENCHMARK(BM_Hanging1000SmoothL2)->Unit(benchmark::kMillisecond)->UseRealTime();

// ---------------------------------------------------------------------------
// Same-run comparison with scipy.

double
median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

void
compare_with_scipy()
{
    const StrokeImage& img = edt_image();
    std::vector<double> ours;
    std::vector<double> squared;
    for (int k = 0; k < 5; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        dfx::squared_distance_transform(img.mask.data(), img.width, img.height, squared, 2);
        ours.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
    }
    const double ours_ms = median(ours);
    std::printf("\nEDT 3840x2160 (%zu stroke pixels), ours, 2 threads: median of 5 = %.1f ms\n",
        size_t(std::count(img.mask.begin(), img.mask.end(), 1)), ours_ms);
    if (std::getenv("DFX_BENCH_NO_SCIPY")) {
        std::printf("scipy comparison skipped (DFX_BENCH_NO_SCIPY)\n");
        return;
    }
    const std::string mask_path = "/tmp/dfx_bench_edt_mask.bin",
                      script_path = "/tmp/dfx_bench_edt.py";
    std::ofstream(mask_path, std::ios::binary)
        .write(reinterpret_cast<const char*>(img.mask.data()), std::streamsize(img.mask.size()));
    std::ofstream(script_path)
        << "import sys, time, numpy as np\n"
           "from scipy import ndimage\n"
           "m = np.fromfile(sys.argv[1], dtype=np.uint8).reshape(int(sys.argv[3]), "
           "int(sys.argv[2]))\n"
           "p = np.pad(m, 1)\n"
           "t = []\n"
           "for _ in range(3):\n"
           "    t0 = time.perf_counter(); d = ndimage.distance_transform_edt(p); "
           "t.append(time.perf_counter() - t0)\n"
           "print(sorted(t)[1] * 1000.0)\n";
    const std::string cmd = "/usr/bin/python3 " + script_path + " " + mask_path + " "
        + std::to_string(img.width) + " " + std::to_string(img.height);
    FILE* pipe = popen(cmd.c_str(), "r");
    double scipy_ms = -1;
    if (pipe) {
        if (std::fscanf(pipe, "%lf", &scipy_ms) != 1)
            scipy_ms = -1;
        pclose(pipe);
    }
    if (scipy_ms > 0)
        std::printf("EDT 3840x2160, scipy.ndimage.distance_transform_edt: median of 3 = %.1f ms\n"
                    "ratio scipy / ours = %.1fx\n",
            scipy_ms, scipy_ms / ours_ms);
    else
        std::printf("scipy not available (/usr/bin/python3 with scipy): no ratio\n");
}

} // namespace

// Process CPU time of all threads (getrusage), for a load-independent figure.
double
process_cpu_ms()
{
    rusage usage {};
    getrusage(RUSAGE_SELF, &usage);
    return 1e3 * (usage.ru_utime.tv_sec + usage.ru_stime.tv_sec)
        + 1e-3 * (usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
}

void
cpu_time_summary()
{
    RestingScene& s = resting_scene();
    std::vector<double> wall, cpu;
    size_t triangles = 0;
    for (int k = 0; k < 3; ++k) {
        const double c0 = process_cpu_ms();
        const auto t0 = std::chrono::steady_clock::now();
        dfx::MeshList smoothed;
        dfx::RestingResult resting;
        dfx::build_resting_meshes(resting, s.proxy, s.heightfield, {}, 2);
        smooth_all(resting.meshes, smoothed, 2);
        wall.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
        cpu.push_back(process_cpu_ms() - c0);
        triangles = 0;
        for (const auto& m : smoothed)
            triangles += m.triangles.size();
    }
    std::printf("\n500 resting droplets, mesh + Loop level 2 (%zu triangles): median wall %.0f ms, "
                "median process CPU (all threads) %.0f ms -> about %.0f ms on 2 idle cores\n",
        triangles, median(wall), median(cpu), median(cpu) / 2.0);
    const dfx::MeshList hanging = hanging_meshes(1000);
    wall.clear();
    cpu.clear();
    for (int k = 0; k < 3; ++k) {
        const double c0 = process_cpu_ms();
        const auto t0 = std::chrono::steady_clock::now();
        dfx::MeshList generated = hanging_meshes(1000), smoothed;
        smooth_all(generated, smoothed, 2);
        wall.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
        cpu.push_back(process_cpu_ms() - c0);
    }
    std::printf(
        "1000 hanging droplets, generate + Loop level 2: median wall %.0f ms, median process "
        "CPU %.0f ms -> about %.0f ms on 2 idle cores\n",
        median(wall), median(cpu), median(cpu) / 2.0);
}

int
main(int argc, char** argv)
{
    benchmark::Initialize(&argc, argv);
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    compare_with_scipy();
    cpu_time_summary();
    return 0;
}
