// SPDX-License-Identifier: Apache-2.0
#include "differential_composite.h"

#include <cstring>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/composite.h>
#include <dfx/finite.h>
#include <dfx/metadata.h>

using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

namespace {

std::string
describe(const ImageBuf& buf, const char* role)
{
    const OIIO::ImageSpec& s = buf.spec();
    std::string name = buf.name();
    return std::string(role) + (name.empty() ? "" : " '" + name + "'") + " ("
        + std::to_string(s.width) + "x" + std::to_string(s.height) + ", "
        + std::to_string(s.nchannels) + " channels)";
}

bool
check_inputs(ImageBuf& dst, const ImageBuf& I, const ImageBuf& I_aug, const ImageBuf& I_naug,
    const ImageBuf& M)
{
    const ImageBuf* images[] = { &I, &I_aug, &I_naug, &M };
    const char* roles[] = { "I", "I_aug", "I_naug", "M" };
    for (int k = 0; k < 4; ++k)
        if (!images[k]->initialized() || images[k]->spec().nchannels < 1) {
            dst.errorfmt("DifferentialComposite: input {} is empty", roles[k]);
            return false;
        }
    for (int k = 1; k < 4; ++k) {
        const OIIO::ImageSpec &a = I.spec(), &b = images[k]->spec();
        if (a.width != b.width || a.height != b.height || a.x != b.x || a.y != b.y) {
            dst.errorfmt("DifferentialComposite: size mismatch between {} and {}", describe(I, "I"),
                describe(*images[k], roles[k]));
            return false;
        }
        if (k < 3 && a.nchannels != b.nchannels) {
            dst.errorfmt("DifferentialComposite: channel count mismatch between {} and {}",
                describe(I, "I"), describe(*images[k], roles[k]));
            return false;
        }
    }
    // No silent NaN (docs/design.md §14): the formula passes a NaN through.
    for (int k = 0; k < 4; ++k)
        if (!require_finite(
                dst, *images[k], std::string("DifferentialComposite: input '") + roles[k] + "'"))
            return false;
    // A coverage outside [0, 1] extrapolates the blend instead of mixing.
    ROI first = M.roi();
    first.chend = first.chbegin + 1;
    const auto stats = OIIO::ImageBufAlgo::computePixelStats(M, first);
    if (!stats.min.empty() && (stats.min[0] < 0.0f || stats.max[0] > 1.0f)) {
        dst.errorfmt("DifferentialComposite: input 'M' (coverage, first channel) ranges over "
                     "[{}, {}], outside [0, 1]",
            stats.min[0], stats.max[0]);
        return false;
    }
    return true;
}

// The kernel: pure, writes only its ROI of dst (docs/adding-an-operator.md). All inputs are
// float images in memory; rows are walked with raw pointers (the iterator form
// costs ~3x here, and this operator is memory-bound).
// `alpha`: the channel of dst that gets M + (1 − M)·A_I (−1: none), `alpha_in`
// I's alpha channel (−1: none, A_I = 0).
void
differential_composite_impl(ImageBuf& dst, const ImageBuf& I, const ImageBuf& I_aug,
    const ImageBuf& I_naug, const ImageBuf& M, ROI roi, int alpha, int alpha_in)
{
    const int chbegin = roi.chbegin, chend = roi.chend;
    const int nch_dst = dst.nchannels(), nch = I.nchannels(), nch_m = M.nchannels();
    for (int y = roi.ybegin; y < roi.yend; ++y) {
        float* out = static_cast<float*>(dst.pixeladdr(roi.xbegin, y));
        const float* i = static_cast<const float*>(I.pixeladdr(roi.xbegin, y));
        const float* aug = static_cast<const float*>(I_aug.pixeladdr(roi.xbegin, y));
        const float* naug = static_cast<const float*>(I_naug.pixeladdr(roi.xbegin, y));
        const float* m = static_cast<const float*>(M.pixeladdr(roi.xbegin, y));
        for (int x = roi.xbegin; x < roi.xend;
             ++x, out += nch_dst, i += nch, aug += nch, naug += nch, m += nch_m) {
            const float coverage = m[0];
            for (int c = chbegin; c < chend; ++c)
                out[c] = differential_composite_value(i[c], aug[c], naug[c], coverage);
            if (alpha >= 0)
                out[alpha] = coverage + (1.0f - coverage) * (alpha_in >= 0 ? i[alpha_in] : 0.0f);
        }
    }
}

} // namespace

const ParamTable<DifferentialCompositeSettings>&
differential_composite_params()
{
    using S = DifferentialCompositeSettings;
    static const auto table = ParamTable<S>().add("alpha", &S::alpha,
        "give the result an alpha channel A = M + (1-M)*A_photo (M where the photo has no alpha): "
        "a droplet matte; the colour stays the full composite");
    return table;
}

bool
differential_composite(ImageBuf& dst, const ImageBuf& I, const ImageBuf& I_aug,
    const ImageBuf& I_naug, const ImageBuf& M, const DifferentialCompositeSettings& settings,
    ROI roi, int nthreads)
{
    if (!check_inputs(dst, I, I_aug, I_naug, M))
        return false;
    if (!roi.defined())
        roi = I.roi();
    roi.chend = std::min(roi.chend, I.nchannels());
    const int alpha_in = I.spec().alpha_channel;
    const int alpha = !settings.alpha ? -1 : alpha_in >= 0 ? alpha_in : I.nchannels();
    const int needed = std::max(roi.chend, alpha + 1);
    if (!dst.initialized()) {
        OIIO::ImageSpec spec = I.spec();
        spec.set_format(OIIO::TypeFloat);
        spec.set_roi(roi);
        spec.nchannels = needed;
        spec.channelnames = I.spec().channelnames;
        if (alpha >= I.nchannels())
            spec.channelnames.push_back("A");
        spec.alpha_channel = alpha >= 0 ? alpha : alpha_in;
        dst.reset(spec);
        copy_dfx_metadata(dst.specmod(), I_aug.spec());
    } else if (dst.spec().format != OIIO::TypeFloat || !dst.localpixels()
        || dst.nchannels() < needed) {
        dst.errorfmt("DifferentialComposite: the destination must be a float image in memory "
                     "with at least {} channels",
            needed);
        return false;
    }
    // The iterators read float; convert any other pixel type once up front.
    auto as_float = [](const ImageBuf& src, ImageBuf& tmp) -> const ImageBuf& {
        if (src.spec().format == OIIO::TypeFloat && src.localpixels())
            return src;
        tmp.copy(src, OIIO::TypeFloat);
        return tmp;
    };
    ImageBuf t0, t1, t2, t3;
    const ImageBuf& fI = as_float(I, t0);
    const ImageBuf& fA = as_float(I_aug, t1);
    const ImageBuf& fN = as_float(I_naug, t2);
    const ImageBuf& fM = as_float(M, t3);
    OIIO::ImageBufAlgo::parallel_image(roi, OIIO::paropt(nthreads),
        [&](ROI tile) { differential_composite_impl(dst, fI, fA, fN, fM, tile, alpha, alpha_in); });
    return true;
}

ImageBuf
differential_composite(const ImageBuf& I, const ImageBuf& I_aug, const ImageBuf& I_naug,
    const ImageBuf& M, const DifferentialCompositeSettings& settings, ROI roi, int nthreads)
{
    ImageBuf dst;
    if (!differential_composite(dst, I, I_aug, I_naug, M, settings, roi, nthreads)
        && !dst.has_error())
        dst.errorfmt("DifferentialComposite: failed");
    return dst;
}

bool
differential_composite_is_identity(const ImageBuf& I_aug, const ImageBuf& I_naug, const ImageBuf& M)
{
    if (I_aug.spec().format != OIIO::TypeFloat || I_naug.spec().format != OIIO::TypeFloat
        || !I_aug.localpixels() || !I_naug.localpixels())
        return false;
    if (I_aug.spec().image_bytes() != I_naug.spec().image_bytes())
        return false;
    if (std::memcmp(I_aug.localpixels(), I_naug.localpixels(), I_aug.spec().image_bytes()) != 0)
        return false;
    // Is M zero everywhere (first channel)?
    ROI first = M.roi();
    first.chend = first.chbegin + 1;
    const auto range = OIIO::ImageBufAlgo::computePixelStats(M, first);
    return range.min.size() && range.min[0] == 0.0f && range.max[0] == 0.0f;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
DifferentialCompositeOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "DifferentialComposite";
        d.verb = "diffcomp";
        d.help = "Differential composite: I_f = M*I_aug + (1-M)*(I_aug + I - I_naug)";
        d.description
            = "Paper §6 (Debevec 1998): per pixel and channel\n"
              "    I_f = M ⊙ I_aug + (1 − M) ⊙ (I_aug + I − I_naug)\n"
              "Stack order: dfxtool I.exr I_aug.exr I_naug.exr M.exr --diffcomp -o out.exr\n"
              "(M is the first channel of the fourth image). I, I_aug and I_naug must have the\n"
              "same size and channel count. Where M = 0 and I_aug = I_naug the photo passes\n"
              "through bit-exactly; when that holds everywhere the input I is pushed unchanged.\n"
              "alpha=1 gives the result an alpha channel A = M + (1 − M)·A_I (M where I has no\n"
              "alpha; I's own alpha channel is replaced, else \"A\" is appended): a droplet "
              "matte,\n"
              "the colour stays the full composite (not premultiplied by A).";
        d.inputs = { { "I", PortKind::Colour, "the photo" },
            { "I_aug", PortKind::Colour, "render with the droplets" },
            { "I_naug", PortKind::Colour, "render without the droplets" },
            { "M", PortKind::Data, "droplet coverage in [0,1] (first channel)" } };
        d.outputs = { { "I_f", PortKind::Colour, "the composite" } };
        d.params = differential_composite_params().declarations();
        d.supports_roi = true; // the output covers the ROI only (ImageBufAlgo)
        return d;
    }();
    return d;
}

bool
DifferentialCompositeOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    DifferentialCompositeSettings settings;
    if (!differential_composite_params().parse(params, settings, ctx))
        return false;
    const ImageBuf &I = *inputs[0].image, &I_aug = *inputs[1].image, &I_naug = *inputs[2].image,
                   &M = *inputs[3].image;
    ImageBuf check;
    if (!check_inputs(check, I, I_aug, I_naug, M))
        return ctx.fail(check.geterror());
    // Identity is free: nothing to add, pass the photo through (docs/adding-an-operator.md).
    if (!ctx.roi.defined() && !settings.alpha
        && differential_composite_is_identity(I_aug, I_naug, M)) {
        ctx.info("identity (I_aug == I_naug, M == 0): photo passed through");
        outputs = { inputs[0] };
        return true;
    }
    ImageBuf dst;
    if (!differential_composite(dst, I, I_aug, I_naug, M, settings, ctx.roi, ctx.nthreads))
        return ctx.fail(dst.geterror());
    outputs = { Item::colour(std::move(dst), inputs[0].colorspace) };
    return true;
}

} // namespace dfx
