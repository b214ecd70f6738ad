// SPDX-License-Identifier: Apache-2.0
// PhotoEnv: the photo's surroundings as a lat-long panorama (photo_env.h,
// README.md beside this file).
#include "photo_env.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>
#include <tbb/parallel_for.h>

#include <dfx/backplate.h>
#include <dfx/camera.h>
#include <dfx/constants.h>
#include <dfx/image_io.h>
#include <dfx/latlong.h>
#include <dfx/parallel.h>

namespace dfx {

using OIIO::ImageBuf;
using OIIO::ImageSpec;

const ParamTable<PhotoEnvSettings>&
photo_env_params()
{
    using S = PhotoEnvSettings;
    static const auto table = ParamTable<S>().add(
        "width", &S::width, "panorama width in texels, even (height = width/2)", 16, 16384);
    return table;
}

bool
photo_env(PhotoEnvResult& out, const ImageBuf& photo, const ImageBuf& proxy,
    const PhotoEnvSettings& o, OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(out, roi, "PhotoEnv: a region of interest is not supported"))
        return false;
    if (!photo.initialized() || photo.nchannels() < 3) {
        out.errorfmt("PhotoEnv: photo needs 3 colour channels (it has {})",
            photo.initialized() ? photo.nchannels() : 0);
        return false;
    }
    if (!proxy.initialized()) {
        out.error("PhotoEnv: proxy is empty");
        return false;
    }
    if (o.width < 16 || o.width % 2 != 0) {
        out.errorfmt("PhotoEnv: width={} must be even and at least 16", o.width);
        return false;
    }
    const ImageSpec& ps = photo.spec();
    const ImageSpec& xs = proxy.spec();
    double hfov = 0, pitch = 0, roll = 0;
    if (!get_camera_metadata(xs, hfov, pitch, roll)) {
        out.error("PhotoEnv: proxy has no camera metadata (dfx:hfov, dfx:pitch, dfx:roll): "
                  "give a --proxy output made on this photo");
        return false;
    }
    if (!same_data_and_display_windows(xs, ps)) {
        out.errorfmt("PhotoEnv: the proxy is {} but the photo is {}: make the proxy on this photo",
            windows_text(xs), windows_text(ps));
        return false;
    }
    CameraPose pose;
    bool posed = false;
    std::string why;
    if (!get_pose_metadata(xs, pose, posed, &why)) {
        out.error("PhotoEnv: proxy: " + why);
        return false;
    }
    const Camera camera = make_camera(ps, hfov, pitch, roll);
    Backplate backplate;
    backplate.load(photo);

    const int W = o.width, H = o.width / 2;
    // The scene's panorama is seen in DropletFX's world turned by −yaw
    // (DropletRender: panorama yaw = env_yaw − yaw).
    const double yaw = -pose.yaw_degrees * k_pi / 180.0;
    const float radius = float(0.5 * k_pi / H); // half a texel's angular height
    // Working image, two turns wide: column j holds the final column
    // (j + W/2) mod W, so the photo (around −Z, the final seam) sits at W/2 and
    // again at 3W/2, and the fill between them (one whole turn, read back from
    // columns W/2 .. 3W/2) meets itself continuously at the seam and behind
    // the camera.
    const int WW = 2 * W;
    ImageSpec ws(WW, H, 4, OIIO::TypeFloat);
    ws.channelnames = { "R", "G", "B", "A" };
    ws.alpha_channel = 3;
    ImageBuf work(ws); // zero-initialised local float pixels, filled below
    float* px = static_cast<float*>(work.localpixels());
    std::vector<double> row_cover(size_t(H), 0.0);
    run_with_threads(nthreads, [&] {
        tbb::parallel_for(0, H, [&](int i) {
            double cover = 0;
            for (int jf = 0; jf < W; ++jf) {
                Imath::V3f sum(0.0f);
                float weight = 0.0f;
                for (int sy = 0; sy < 2; ++sy)
                    for (int sx = 0; sx < 2; ++sx) {
                        const double s = (jf + 0.25 + 0.5 * sx) / W;
                        const double t = (i + 0.25 + 0.5 * sy) / H;
                        const Imath::V3d d = direction_from_latlong(s, t, yaw);
                        Imath::V3f L;
                        const float w = backplate.lookup(
                            camera, Imath::V3f(float(d.x), float(d.y), float(d.z)), radius, L);
                        sum += w * L;
                        weight += w;
                    }
                const float a = 0.25f * weight;
                // Premultiplied (OIIO's associated alpha): colour · a.
                const int j = (jf + W / 2) % W;
                for (int copy : { j, j + W }) {
                    float* p = &px[(size_t(i) * WW + copy) * 4];
                    for (int c = 0; c < 3; ++c)
                        p[c] = 0.25f * sum[c];
                    p[3] = a;
                }
                cover += a;
            }
            row_cover[size_t(i)] = cover * latlong_texel_solid_angle(i, W, H);
        });
    });
    double covered = 0;
    for (double v : row_cover)
        covered += v;
    out.frame_fraction = covered / (4.0 * k_pi);
    if (!(covered > 0)) {
        out.error("PhotoEnv: no panorama texel sees the photo (its camera's field of view is "
                  "empty)");
        return false;
    }
    ImageBuf filled;
    if (!OIIO::ImageBufAlgo::fillholes_pushpull(filled, work, {}, nthreads)) {
        out.error("PhotoEnv: push-pull fill: " + filled.geterror());
        return false;
    }
    // The middle turn, without the alpha (1 everywhere after the fill). The fill
    // averages non-negative texels (the backplate reads negatives as 0).
    const int rgb[3] = { 0, 1, 2 };
    out.panorama = OIIO::ImageBufAlgo::channels(
        OIIO::ImageBufAlgo::cut(filled, OIIO::ROI(W / 2, W / 2 + W, 0, H), nthreads), 3, rgb);
    OIIO::ImageSpec& spec = out.panorama.specmod();
    spec.channelnames = { "R", "G", "B" };
    spec.alpha_channel = -1;
    spec.attribute("dfx:envsource", "photo");
    spec.attribute("dfx:photoenv_frame_fraction", float(out.frame_fraction));
    out.info(OIIO::Strutil::fmt::format(
        "panorama {}x{}: the photo covers {:.2f} % of the sphere, the rest is its push-pull fill",
        W, H, 100.0 * out.frame_fraction));
    return true;
}

PhotoEnvResult
photo_env(const ImageBuf& photo, const ImageBuf& proxy, const PhotoEnvSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    PhotoEnvResult r;
    photo_env(r, photo, proxy, settings, roi, nthreads);
    return r;
}

const OpDecl&
PhotoEnvOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "PhotoEnv";
        d.verb = "photoenv";
        d.help = "Lat-long panorama of the photo's surroundings (the frame, push-pull filled)";
        d.description
            = "Each texel's direction is projected into the photo through the proxy's camera\n"
              "(the background taken as far away, as DropletRender's backplate does): inside\n"
              "the frame the photo averaged over the texel, fading over the frame's border;\n"
              "outside, OpenImageIO's push-pull fill continues the frame's colours over the\n"
              "sphere. The pixels are the photo's radiance (the stroke solve's units): use it\n"
              "as DropletRender's env, as it is or after --shrescale. The sun is not in it.\n"
              "Metadata: dfx:envsource = photo, dfx:photoenv_frame_fraction.\n"
              "Stack: photo proxy --photoenv   (pops 2, pushes the panorama)";
        d.inputs = { { "photo", PortKind::Colour, "the photo (scene-linear)" },
            { "proxy", PortKind::Data, "a --proxy output made on the photo (its camera)" } };
        d.outputs = { { "panorama", PortKind::Colour, "lat-long RGB, width x width/2" } };
        d.params = photo_env_params().declarations();
        return d;
    }();
    return d;
}

bool
PhotoEnvOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    PhotoEnvSettings settings;
    if (!photo_env_params().parse(params, settings, ctx))
        return false;
    PhotoEnvResult result
        = photo_env(*inputs[0].image, *inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::colour(std::move(result.panorama), inputs[0].colorspace, "photoenv") };
    return true;
}

} // namespace dfx
