// SPDX-License-Identifier: Apache-2.0
// The compositor passes (README "Passes"): the layers from which
//
//   final = droplets over (photo · relight + delta)
//         = droplets.RGB + (1 − droplets.A) · (photo · relight + delta)
//
// rebuilds DifferentialComposite's result, and the id of the droplet each
// pixel sees. Written from the renderer's per-pixel results with the one
// composite expression of dfx/composite.h, so the rebuild is exact up to
// float rounding.
#include <cstdio>

#include <OpenImageIO/strutil.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/composite.h>
#include <dfx/layouts.h>

#include "renderer.h"

namespace dfx::render {

namespace {

// Channels of k_render_passes_layout.
enum PassChannel {
    k_droplets = 0, // R, G, B, then A = M
    k_relight = 4,
    k_delta = 7,
    k_shadow = 10,
    k_caustic = 11,
    k_id = 14,
};
constexpr int k_pass_channels = int(k_render_passes_layout.size());

// One pixel's layers, per channel c of R, G, B. With F the composite of
// (I, a, n, M), the part of the pixel the droplets do not cover must hold
//   X = (F − D)/(1 − M)   (M < 1; = F where M = 0)
// which is the photo under the change of light the droplets make there,
// I + (P − n) with P the proxy's radiance with droplets. The light ratio
// relight = P/n (n > k_relight_min_naug; else 1) expresses it as a product
// with the photo; delta = X − I·relight is what that product misses:
// (n − I)(relight − 1) where the model differs from the photo, the whole
// change where n ≈ 0. Where M = 1 the pixel is the droplets: D = F (their
// radiance as composited), relight 1, delta 0.
void
pixel_layers(const PassSources& s, size_t i, float* out)
{
    const float M = s.coverage ? s.coverage[i] : 0.0f;
    for (int c = 0; c < 3; ++c) {
        const size_t k = i * size_t(s.nch) + size_t(c);
        const float I = s.photo[k], n = s.naug[k];
        const float F = differential_composite_value(I, s.aug[k], n, M);
        float D = 0, X = F;
        if (M >= 1.0f) {
            D = F, X = I;
        } else if (M > 0.0f) {
            D = s.droplets[i][c];
            X = (F - D) / (1.0f - M);
        }
        const float relight = n > k_relight_min_naug ? (n + (X - I)) / n : 1.0f;
        out[k_droplets + c] = D;
        out[k_relight + c] = relight;
        out[k_delta + c] = X - I * relight;
        out[k_caustic + c] = s.caustic ? s.caustic[i][c] : 0.0f;
    }
    out[k_droplets + 3] = M;
    out[k_shadow] = s.shadow ? s.shadow[i] : 0.0f;
    out[k_id] = s.droplet_id ? float(s.droplet_id[i]) : 0.0f;
}

// JSON string contents: quotes, backslashes and control characters escaped.
std::string
json_escape(const std::string& text)
{
    std::string out;
    for (const char ch : text) {
        if (ch == '"' || ch == '\\') {
            out += '\\';
            out += ch;
        } else if (static_cast<unsigned char>(ch) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", unsigned(static_cast<unsigned char>(ch)));
            out += buf;
        } else {
            out += ch;
        }
    }
    return out;
}

} // namespace

ImageBuf
render_passes(const PassSources& sources, const ImageSpec& photo_spec)
{
    // The plate's metadata and windows; the colour tags are the host's
    // (the passes travel as a colour item of the photo's colour space).
    ImageSpec spec = photo_spec;
    spec.nchannels = k_pass_channels;
    spec.set_format(OIIO::TypeFloat);
    spec.channelnames = k_render_passes_layout.channel_names();
    spec.alpha_channel = k_droplets + 3;
    spec.z_channel = -1;
    // The id stays float whatever the output type: half holds integers
    // exactly only up to 2048 (dfx/image_io.h write_image_file).
    spec.channelformats.assign(size_t(k_pass_channels), OIIO::TypeUnknown);
    spec.channelformats[k_id] = OIIO::TypeFloat;
    spec.attribute("dfx:passes",
        "final = droplets over (photo * relight + delta); id: input mesh index + 1, 0 = none "
        "(dfx:droplet_ids)");
    // Filled in place when ImageBuf keeps the pixels as contiguous floats (it
    // stores every channel in spec.format whatever channelformats say): no
    // second copy of ~120 MB at 1080p.
    const size_t n = size_t(sources.width) * size_t(sources.height);
    const size_t stride = size_t(k_pass_channels) * sizeof(float);
    ImageBuf passes(spec, OIIO::InitializePixels::No);
    std::vector<float> staging;
    float* pixels = static_cast<float*>(passes.localpixels());
    const bool in_place = pixels && size_t(passes.pixel_stride()) == stride
        && size_t(passes.scanline_stride()) == stride * size_t(sources.width);
    if (!in_place) {
        staging.resize(n * size_t(k_pass_channels));
        pixels = staging.data();
    }
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const auto& r) {
        for (size_t i = r.begin(); i != r.end(); ++i)
            pixel_layers(sources, i, pixels + i * size_t(k_pass_channels));
    });
    if (!in_place)
        passes.set_pixels(passes.roi(), OIIO::TypeFloat, staging.data());
    return passes;
}

std::string
Renderer::droplet_ids_json() const
{
    using OIIO::Strutil::fmt::format;
    std::string out = "[";
    for (size_t j = 0; j < m_droplets.size(); ++j) {
        const DropletGeometry& d = m_droplets[j];
        const V3f& c = m_sphere_centre[j];
        double sx = 0, sy = 0;
        const bool seen = m_camera.project(Imath::V3d(c.x, c.y, c.z), sx, sy);
        out += format("{}{{\"id\": {}, \"mesh\": {}, \"name\": \"{}\", \"centre\": [{:.7g}, "
                      "{:.7g}, {:.7g}], \"radius\": {:.7g}, \"pixel\": {}}}",
            j ? ", " : "", d.source_index + 1, d.source_index, json_escape(d.name), c.x, c.y, c.z,
            m_sphere_radius[j], seen ? format("[{:.2f}, {:.2f}]", sx, sy) : std::string("null"));
    }
    return out + "]";
}

} // namespace dfx::render
