// SPDX-License-Identifier: Apache-2.0
// DropletRender's C++ form: checks, the render's phases in order, threads.
#include <chrono>
#include <cmath>

#include <tbb/task_arena.h>

#include <dfx/image_io.h>

#include "renderer.h"

namespace dfx {

using OIIO::ImageBuf;
using OIIO::ImageSpec;

// --- The C++ form ------------------------------------------------------------------

namespace {

// The settings a render cannot start with, as an error naming the parameter.
std::string
settings_error(const DropletRenderSettings& s)
{
    if (s.spp < 1)
        return "spp=" + std::to_string(s.spp) + ": at least 1 sample per pixel is needed";
    if (s.depth < 1)
        return "depth=" + std::to_string(s.depth) + ": at least 1 interaction is needed";
    if (!(s.ior >= 1.0f) || !std::isfinite(s.ior))
        return "ior must be a finite number >= 1";
    if (!std::isfinite(s.sun_diameter) || s.sun_diameter < 0 || s.sun_diameter > 30)
        return "sun_diameter must lie in [0, 30] degrees";
    return {};
}

// The photo itself three times, M = 0, and (when asked) the passes of no change
// (relight 1, everything else 0).
void
identity_result(DropletRenderResult& out, const ImageBuf& photo, bool make_passes)
{
    out.identity = true;
    out.I_aug.copy(photo, OIIO::TypeFloat);
    out.I_naug.copy(photo, OIIO::TypeFloat);
    ImageSpec mspec(photo.spec().width, photo.spec().height, 1, OIIO::TypeFloat);
    mspec.x = photo.spec().x, mspec.y = photo.spec().y;
    mspec.channelnames = { "A" };
    out.M.reset(mspec, OIIO::InitializePixels::Yes);
    if (!make_passes)
        return;
    std::vector<float> pixels(out.I_aug.spec().image_pixels() * size_t(photo.nchannels()));
    out.I_aug.get_pixels(out.I_aug.roi(), OIIO::TypeFloat, pixels.data());
    render::PassSources src;
    src.width = photo.spec().width, src.height = photo.spec().height;
    src.nch = photo.nchannels();
    src.photo = src.aug = src.naug = pixels.data();
    out.passes = render::render_passes(src, photo.spec());
    out.passes.specmod().attribute("dfx:droplet_ids", "[]");
}

double
seconds_since(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

} // namespace

bool
droplet_render(DropletRenderResult& out, const ImageBuf& photo, const ImageBuf& proxy,
    const ImageBuf& solve, const ImageBuf& env, const MeshList& drops,
    const DropletRenderSettings& settings, OIIO::ROI roi, int nthreads)
{
    out = DropletRenderResult();
    if (!photo.initialized() || !proxy.initialized() || !solve.initialized()
        || !env.initialized()) {
        out.error("an input image is empty (photo, proxy, solve and env are needed)");
        return false;
    }
    if (const std::string why = settings_error(settings); !why.empty()) {
        out.error(why);
        return false;
    }
    if (std::string why; !check_latlong_panorama(env, "env", &why)) {
        out.error(why);
        return false;
    }
    const ProgressFn& progress = settings.progress;
    auto run = [&]() -> bool {
        render::Renderer renderer(settings);
        const auto ts = std::chrono::steady_clock::now();
        std::vector<std::string> warnings;
        std::string error;
        const bool ok = renderer.setup(photo, proxy, solve, env, drops, warnings, &error);
        for (std::string& w : warnings)
            out.warn(std::move(w));
        if (!ok) {
            out.error(error);
            return false;
        }
        if (!renderer.has_droplets()) {
            if (!drops.empty())
                out.warn("no usable droplets: the outputs are the photo");
            identity_result(out, photo, settings.make_passes);
            return true;
        }
        DropletRenderStats& stats = out.stats;
        renderer.scene_stats(stats);
        const auto t0 = std::chrono::steady_clock::now();
        stats.setup_seconds = std::chrono::duration<double>(t0 - ts).count();
        const size_t r0 = renderer.rays_cast();
        renderer.photon_pass(stats, progress);
        stats.photon_rays = renderer.rays_cast() - r0;
        const auto tw = std::chrono::steady_clock::now();
        stats.photon_seconds = std::chrono::duration<double>(tw - t0).count();
        renderer.water_pass(stats);
        stats.water_seconds = seconds_since(tw);
        stats.water_rays_cast = renderer.rays_cast() - r0 - stats.photon_rays;
        const auto t1 = std::chrono::steady_clock::now();
        renderer.camera_pass(out, photo, roi, progress);
        stats.camera_seconds = seconds_since(t1);
        stats.total_rays = renderer.rays_cast();
        stats.water_fallbacks = renderer.water_fallbacks();
        if (const std::string e = renderer.embree_errors(); !e.empty()) {
            out.error("Embree: " + e);
            return false;
        }
        return true;
    };
    bool ok = false;
    if (nthreads > 0) {
        tbb::task_arena arena(nthreads);
        arena.execute([&] { ok = run(); });
    } else {
        ok = run();
    }
    if (ok && progress)
        progress(1.0);
    return ok;
}

DropletRenderResult
droplet_render(const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& solve,
    const ImageBuf& env, const MeshList& drops, const DropletRenderSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    DropletRenderResult out;
    droplet_render(out, photo, proxy, solve, env, drops, settings, roi, nthreads);
    return out;
}

} // namespace dfx
