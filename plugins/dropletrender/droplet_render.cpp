// SPDX-License-Identifier: Apache-2.0
// DropletRender's C++ form: checks, the render's phases in order, threads.
#include <chrono>
#include <cmath>

#include <tbb/task_arena.h>

#include "renderer.h"

namespace dfx {

using OIIO::ImageBuf;
using OIIO::ImageSpec;

// --- The C++ form ------------------------------------------------------------------

bool
droplet_render(DropletRenderResult& out, const ImageBuf& photo, const ImageBuf& proxy,
               const ImageBuf& solve, const ImageBuf& env, const MeshList& drops,
               const DropletRenderSettings& settings, std::string* error,
               const ProgressFn& progress)
{
    out = DropletRenderResult();
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    if (!photo.initialized() || !proxy.initialized() || !solve.initialized()
        || !env.initialized())
        return fail("an input image is empty (photo, proxy, solve and env are needed)");
    if (settings.spp < 1)
        return fail("spp=" + std::to_string(settings.spp) + ": at least 1 sample per pixel is needed");
    if (settings.max_depth < 1)
        return fail("depth must be at least 1");
    if (!(settings.ior >= 1.0f) || !std::isfinite(settings.ior))
        return fail("ior must be a finite number ≥ 1");
    if (!std::isfinite(settings.sun_diameter_degrees) || settings.sun_diameter_degrees < 0
        || settings.sun_diameter_degrees > 30)
        return fail("sun_diameter must lie in [0, 30] degrees");

    auto run = [&]() -> bool {
        render::Renderer renderer(settings);
        const auto ts = std::chrono::steady_clock::now();
        if (!renderer.setup(photo, proxy, solve, env, drops, out.warnings, error))
            return false;
        if (!renderer.has_droplets()) {
            if (!drops.empty())
                out.warnings.push_back("no usable droplets: the outputs are the photo");
            out.identity = true;
            out.I_aug.copy(photo, OIIO::TypeFloat);
            out.I_naug.copy(photo, OIIO::TypeFloat);
            ImageSpec mspec(photo.spec().width, photo.spec().height, 1, OIIO::TypeFloat);
            mspec.x = photo.spec().x, mspec.y = photo.spec().y;
            mspec.channelnames = { "A" };
            out.M.reset(mspec, OIIO::InitializePixels::Yes);
            return true;
        }
        renderer.scene_stats(out.stats);
        const auto t0 = std::chrono::steady_clock::now();
        out.stats.setup_seconds = std::chrono::duration<double>(t0 - ts).count();
        const size_t r0 = renderer.rays_cast();
        renderer.photon_pass(out.stats, progress);
        out.stats.photon_rays = renderer.rays_cast() - r0;
        const auto tw = std::chrono::steady_clock::now();
        renderer.water_pass(out.stats);
        out.stats.water_seconds
            = std::chrono::duration<double>(std::chrono::steady_clock::now() - tw).count();
        out.stats.water_rays_cast = renderer.rays_cast() - r0 - out.stats.photon_rays;
        const auto t1 = std::chrono::steady_clock::now();
        renderer.camera_pass(out, photo, progress);
        const auto t2 = std::chrono::steady_clock::now();
        out.stats.photon_seconds = std::chrono::duration<double>(tw - t0).count();
        out.stats.camera_seconds = std::chrono::duration<double>(t2 - t1).count();
        out.stats.total_rays = renderer.rays_cast();
        out.stats.water_fallbacks = renderer.water_fallbacks();
        return true;
    };
    bool ok;
    if (settings.nthreads > 0) {
        tbb::task_arena arena(settings.nthreads);
        arena.execute([&] { ok = run(); });
    } else {
        ok = run();
    }
    if (ok && progress)
        progress(1.0);
    return ok;
}

}  // namespace dfx
