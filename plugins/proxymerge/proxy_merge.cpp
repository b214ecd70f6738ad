// SPDX-License-Identifier: Apache-2.0
// ProxyMask and ProxyMerge: proxies of more than one surface (proxy_merge.h,
// README.md beside this file).
#include "proxy_merge.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/camera.h>
#include <dfx/image_io.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>

namespace dfx {

using OIIO::ImageBuf;
using OIIO::ImageSpec;

const ParamTable<ProxyMaskSettings>&
proxy_mask_params()
{
    static const auto table = ParamTable<ProxyMaskSettings>();
    return table;
}

const ParamTable<ProxyMergeSettings>&
proxy_merge_params()
{
    static const auto table = ParamTable<ProxyMergeSettings>();
    return table;
}

namespace {

constexpr int k_nproxy = int(k_proxy_layout.size());

/// The PROXY channels of an image as a tight float array (7 per pixel, layout
/// order): the image's own pixels when they already are that (a --proxy
/// output), else a copy.
struct ProxyPixels {
    const float* data = nullptr;
    std::vector<float> copy;
};

bool
read_proxy(const ImageBuf& buf, const char* role, const char* op, ProxyPixels& pixels, Result& out)
{
    if (!buf.initialized()) {
        out.errorfmt("{}: {} is empty", op, role);
        return false;
    }
    std::array<int, k_proxy_layout.size()> index;
    std::string why;
    if (!find_layout_channels(buf.spec(), k_proxy_layout, index, &why)) {
        out.errorfmt("{}: {} {}", op, role, why);
        return false;
    }
    const ImageSpec& s = buf.spec();
    const size_t n = size_t(s.width) * size_t(s.height);
    bool in_order = true;
    for (int k = 0; k < k_nproxy; ++k)
        in_order = in_order && index[size_t(k)] == index[0] + k;
    if (in_order && index[0] == 0 && s.nchannels == k_nproxy && s.format == OIIO::TypeFloat
        && s.channelformats.empty() && buf.localpixels() && s.depth == 1) {
        pixels.data = static_cast<const float*>(buf.localpixels());
    } else {
        pixels.copy.resize(n * k_nproxy);
        OIIO::ROI roi = buf.roi();
        if (in_order) {
            roi.chbegin = index[0];
            roi.chend = index[0] + k_nproxy;
            if (!buf.get_pixels(roi, OIIO::TypeFloat, pixels.copy.data())) {
                out.errorfmt("{}: {}: {}", op, role, buf.geterror());
                return false;
            }
        } else {
            std::vector<float> channel(n);
            for (int k = 0; k < k_nproxy; ++k) {
                roi.chbegin = index[size_t(k)];
                roi.chend = roi.chbegin + 1;
                if (!buf.get_pixels(roi, OIIO::TypeFloat, channel.data())) {
                    out.errorfmt("{}: {}: {}", op, role, buf.geterror());
                    return false;
                }
                for (size_t i = 0; i < n; ++i)
                    pixels.copy[i * k_nproxy + size_t(k)] = channel[i];
            }
        }
        pixels.data = pixels.copy.data();
    }
    for (size_t i = 0; i < n * k_nproxy; ++i)
        if (!std::isfinite(pixels.data[i])) {
            const size_t px = i / k_nproxy;
            out.errorfmt("{}: {} has a non-finite {} at pixel ({}, {})", op, role,
                k_proxy_layout.channels[i % k_nproxy], s.x + long(px % size_t(s.width)),
                s.y + long(px / size_t(s.width)));
            return false;
        }
    return true;
}

/// An empty PROXY image of `like`'s windows with `meta`'s dfx: attributes; its
/// local float pixels (7 per pixel, layout order) are for the caller to fill.
ImageBuf
make_proxy(const ImageSpec& like, const ImageSpec& meta)
{
    ImageSpec spec(like.width, like.height, k_nproxy, OIIO::TypeFloat);
    spec.set_roi(like.roi());
    spec.set_roi_full(like.roi_full());
    spec.channelnames.assign(k_proxy_layout.channels.begin(), k_proxy_layout.channels.end());
    copy_dfx_metadata(spec, meta);
    return ImageBuf(spec);
}

} // namespace

bool
proxy_mask(ProxyMergeResult& out, const ImageBuf& proxy, const ImageBuf& mask,
    const ProxyMaskSettings&, OIIO::ROI roi, int nthreads)
{
    const char* op = "ProxyMask";
    if (!require_no_roi(out, roi, "ProxyMask: a region of interest is not supported"))
        return false;
    ProxyPixels in;
    if (!read_proxy(proxy, "the proxy (first input)", op, in, out))
        return false;
    if (!mask.initialized() || mask.nchannels() < 1) {
        out.errorfmt("{}: the mask (second input) is empty", op);
        return false;
    }
    // The mask's data window may start elsewhere (a PNG's starts at 0,0): its size must match.
    if (proxy.spec().width != mask.spec().width || proxy.spec().height != mask.spec().height) {
        out.errorfmt("{}: the mask (second input) is {} but the proxy is {}: paint the mask on "
                     "the photo the proxy was made on",
            op, windows_text(mask.spec()), windows_text(proxy.spec()));
        return false;
    }
    const size_t n = size_t(proxy.spec().width) * size_t(proxy.spec().height);
    std::vector<float> m(n);
    OIIO::ROI first = mask.roi();
    first.chend = first.chbegin + 1;
    if (!mask.get_pixels(first, OIIO::TypeFloat, m.data())) {
        out.errorfmt("{}: the mask (second input): {}", op, mask.geterror());
        return false;
    }
    for (size_t i = 0; i < n; ++i)
        if (!std::isfinite(m[i])) {
            out.errorfmt("{}: the mask (second input) is not finite at pixel ({}, {})", op,
                long(i % size_t(proxy.spec().width)), long(i / size_t(proxy.spec().width)));
            return false;
        }
    out.proxy = make_proxy(proxy.spec(), proxy.spec());
    float* dst = static_cast<float*>(out.proxy.localpixels());
    OIIO::ImageBufAlgo::parallel_image(
        OIIO::ROI(0, int(n), 0, 1), OIIO::paropt(nthreads), [&](OIIO::ROI r) {
            for (int i = r.xbegin; i < r.xend; ++i) {
                const float* p = &in.data[size_t(i) * k_nproxy];
                float* o = &dst[size_t(i) * k_nproxy];
                const float a = p[k_proxy_coverage] * std::clamp(m[size_t(i)], 0.0f, 1.0f);
                if (a > 0.0f) {
                    std::copy(p, p + k_nproxy, o);
                    o[k_proxy_coverage] = a;
                } else {
                    std::fill(o, o + k_nproxy, 0.0f);
                }
            }
        });
    for (size_t i = 0; i < n; ++i)
        out.covered += dst[i * k_nproxy + k_proxy_coverage] > 0.0f ? 1 : 0;
    out.infofmt("ProxyMask: {} of {} pixels stay covered", out.covered, long(n));
    if (out.covered == 0)
        out.warnfmt("ProxyMask: the mask leaves no pixel of the proxy covered (is it black "
                    "where the surface is, or the proxy empty there?)");
    return true;
}

ProxyMergeResult
proxy_mask(const ImageBuf& proxy, const ImageBuf& mask, const ProxyMaskSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    ProxyMergeResult result;
    proxy_mask(result, proxy, mask, settings, roi, nthreads);
    return result;
}

bool
proxy_merge(ProxyMergeResult& out, const ImageBuf& first, const ImageBuf& second,
    const ProxyMergeSettings&, OIIO::ROI roi, int nthreads)
{
    const char* op = "ProxyMerge";
    if (!require_no_roi(out, roi, "ProxyMerge: a region of interest is not supported"))
        return false;
    ProxyPixels a, b;
    if (!read_proxy(first, "the first proxy", op, a, out)
        || !read_proxy(second, "the second proxy", op, b, out))
        return false;
    const ImageSpec &sa = first.spec(), &sb = second.spec();
    if (!same_data_and_display_windows(sa, sb)) {
        out.errorfmt("{}: the first proxy is {} but the second is {}: make both on one photo", op,
            windows_text(sa), windows_text(sb));
        return false;
    }
    // One camera: the lens and the pose of the two must agree.
    double hfov[2], pitch[2], roll[2];
    const ImageSpec* specs[2] = { &sa, &sb };
    for (int k = 0; k < 2; ++k)
        if (!get_camera_metadata(*specs[k], hfov[k], pitch[k], roll[k])) {
            out.errorfmt("{}: the {} proxy has no camera metadata (dfx:hfov, dfx:pitch, "
                         "dfx:roll; --proxy writes them)",
                op, k == 0 ? "first" : "second");
            return false;
        }
    const double tol = 1e-4; // degrees; the metadata are floats
    if (std::abs(hfov[0] - hfov[1]) > tol || std::abs(pitch[0] - pitch[1]) > tol
        || std::abs(roll[0] - roll[1]) > tol) {
        out.errorfmt("{}: the two proxies have different cameras (hfov {} / {}, pitch {} / {}, "
                     "roll {} / {} degrees): give both --proxy the same hfov=, pitch=, roll=",
            op, hfov[0], hfov[1], pitch[0], pitch[1], roll[0], roll[1]);
        return false;
    }
    std::vector<float> pose[2];
    bool posed[2];
    for (int k = 0; k < 2; ++k)
        posed[k] = get_float_array(*specs[k], "dfx:world_from_camera", pose[k], 16);
    bool pose_differs = posed[0] != posed[1];
    for (int i = 0; !pose_differs && posed[0] && i < 16; ++i)
        pose_differs = std::abs(pose[0][size_t(i)] - pose[1][size_t(i)]) > 1e-5f;
    if (pose_differs) {
        out.errorfmt("{}: the two proxies have different camera poses (dfx:world_from_camera "
                     "{}): give both --proxy the same camera= or world_from_camera=",
            op,
            posed[0] == posed[1] ? "differs"
                                 : (posed[0] ? "only on the first" : "only on the second"));
        return false;
    }

    // Metadata: the first's, then what only the second has; the shapes joined.
    ImageSpec meta = sa;
    for (const OIIO::ParamValue& p : sb.extra_attribs)
        if (OIIO::Strutil::starts_with(p.name().string(), "dfx:")
            && !meta.extra_attribs.contains(p.name()))
            meta.attribute(p.name().string(), p.type(), p.data());
    const std::string da = sa.get_string_attribute("dfx:proxy", "a proxy"),
                      db = sb.get_string_attribute("dfx:proxy", "a proxy");
    meta.attribute("dfx:proxy", da + " + " + db);
    out.proxy = make_proxy(sa, meta);
    float* merged = static_cast<float*>(out.proxy.localpixels());

    const size_t n = size_t(sa.width) * size_t(sa.height);
    std::vector<uint8_t> from_second(n, 0);
    OIIO::ImageBufAlgo::parallel_image(
        OIIO::ROI(0, int(n), 0, 1), OIIO::paropt(nthreads), [&](OIIO::ROI r) {
            for (int i = r.xbegin; i < r.xend; ++i) {
                const float* p[2]
                    = { &a.data[size_t(i) * k_nproxy], &b.data[size_t(i) * k_nproxy] };
                const float cov[2] = { p[0][k_proxy_coverage], p[1][k_proxy_coverage] };
                float* o = &merged[size_t(i) * k_nproxy];
                if (!(cov[0] > 0.0f) && !(cov[1] > 0.0f)) {
                    std::fill(o, o + k_nproxy, 0.0f);
                    continue;
                }
                if (!(cov[1] > 0.0f) || !(cov[0] > 0.0f)) {
                    const int k = cov[0] > 0.0f ? 0 : 1;
                    std::copy(p[k], p[k] + k_nproxy, o);
                    from_second[size_t(i)] = uint8_t(k);
                    continue;
                }
                auto distance2 = [](const float* q) {
                    return double(q[k_proxy_px]) * q[k_proxy_px]
                        + double(q[k_proxy_py]) * q[k_proxy_py]
                        + double(q[k_proxy_pz]) * q[k_proxy_pz];
                };
                const int near = distance2(p[0]) <= distance2(p[1]) ? 0 : 1, far = 1 - near;
                // The surface at the pixel centre: the nearer one unless it covers
                // less than half the pixel and less than the farther one does.
                const int seen = (cov[near] >= 0.5f || cov[near] >= cov[far]) ? near : far;
                std::copy(p[seen], p[seen] + k_nproxy, o);
                o[k_proxy_coverage] = std::min(1.0f, cov[near] + (1.0f - cov[near]) * cov[far]);
                from_second[size_t(i)] = uint8_t(seen);
            }
        });
    for (size_t i = 0; i < n; ++i)
        if (merged[i * k_nproxy + k_proxy_coverage] > 0.0f) {
            ++out.covered;
            out.from_second += from_second[i];
        }

    out.infofmt("ProxyMerge: {} covered pixels, {} of them from the second proxy ({})", out.covered,
        out.from_second, db);
    return true;
}

ProxyMergeResult
proxy_merge(const ImageBuf& first, const ImageBuf& second, const ProxyMergeSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    ProxyMergeResult result;
    proxy_merge(result, first, second, settings, roi, nthreads);
    return result;
}

// ---------------------------------------------------------------------------
// The operators
// ---------------------------------------------------------------------------

const OpDecl&
ProxyMaskOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "ProxyMask";
        d.verb = "proxymask";
        d.help = "Limit a proxy to a painted region (coverage x mask)";
        d.description
            = "A = A_proxy * clamp(m, 0, 1), m the mask's first channel (white = the surface);\n"
              "N = P = 0 where A becomes 0. A plane proxy covers the whole frame: masked, it\n"
              "is a flat leaf or blade of the mask's outline. The mask has the proxy's size\n"
              "(paint it on the photo); its antialiased edge becomes the coverage's.\n"
              "Metadata: the proxy's.\n"
              "Stack: proxy mask --proxymask   (pops 2, pushes the masked proxy)";
        d.inputs = { { "proxy", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A (--proxy)" },
            { "mask", PortKind::Data, "first channel in [0,1]: 1 on the surface" } };
        d.outputs = { { "proxy", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A" } };
        d.params = proxy_mask_params().declarations();
        return d;
    }();
    return d;
}

bool
ProxyMaskOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ProxyMaskSettings settings;
    if (!proxy_mask_params().parse(params, settings, ctx))
        return false;
    ProxyMergeResult result
        = proxy_mask(*inputs[0].image, *inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::data(std::move(result.proxy), "proxymask") };
    return true;
}

const OpDecl&
ProxyMergeOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "ProxyMerge";
        d.verb = "proxymerge";
        d.help = "Union of two proxies of one camera (the nearer surface wins)";
        d.description
            = "Per pixel, N and P of the surface seen at the pixel centre: the nearer one\n"
              "(smaller |P|) when it covers at least half the pixel or more than the farther\n"
              "one, else the farther one. A = A_near + (1 - A_near) * A_far (the union; exact\n"
              "when at most one silhouette crosses the pixel).\n"
              "Both proxies must be made on one photo with one camera (dfx:hfov, dfx:pitch,\n"
              "dfx:roll, dfx:world_from_camera). Metadata: the first proxy's (e.g. the lens\n"
              "--dofestimate measured on it), plus attributes only the second has;\n"
              "dfx:proxy = \"first + second\".\n"
              "Stack: first second --proxymerge   (pops 2, pushes the merged proxy)";
        d.inputs = { { "first", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A (--proxy)" },
            { "second", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A (--proxy)" } };
        d.outputs = { { "proxy", PortKind::Data, "N.X N.Y N.Z P.X P.Y P.Z A" } };
        d.params = proxy_merge_params().declarations();
        return d;
    }();
    return d;
}

bool
ProxyMergeOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ProxyMergeSettings settings;
    if (!proxy_merge_params().parse(params, settings, ctx))
        return false;
    ProxyMergeResult result
        = proxy_merge(*inputs[0].image, *inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    outputs = { Item::data(std::move(result.proxy), "proxymerge") };
    return true;
}

} // namespace dfx
