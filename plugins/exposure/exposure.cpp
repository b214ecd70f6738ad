// SPDX-License-Identifier: Apache-2.0
#include "exposure.h"

#include <cmath>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>

namespace dfx {

const ParamTable<ExposureSettings>&
exposure_params()
{
    using S = ExposureSettings;
    static const auto table = ParamTable<S>().add(
        "stops", &S::stops, "exposure change in stops (x2 per stop)", -20, 20);
    return table;
}

bool
exposure(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, const ExposureSettings& settings,
    OIIO::ROI roi, int nthreads)
{
    if (!src.initialized()) {
        dst.errorfmt("Exposure: the input image is empty");
        return false;
    }
    std::vector<float> gain(size_t(src.nchannels()), std::exp2(settings.stops));
    if (src.spec().alpha_channel >= 0)
        gain[size_t(src.spec().alpha_channel)] = 1.0f;
    return OIIO::ImageBufAlgo::mul(dst, src, gain, roi, nthreads);
}

OIIO::ImageBuf
exposure(const OIIO::ImageBuf& src, const ExposureSettings& settings, OIIO::ROI roi, int nthreads)
{
    OIIO::ImageBuf dst;
    if (!exposure(dst, src, settings, roi, nthreads) && !dst.has_error())
        dst.errorfmt("Exposure: failed");
    return dst;
}

const OpDecl&
ExposureOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "Exposure";
        d.verb = "exposure";
        d.help = "Scale a scene-linear image by 2^stops (the example operator)";
        d.description = "Every colour channel x 2^stops; alpha is copied. stops=0 passes the\n"
                        "input through unchanged. Stack: image --exposure:stops=1";
        d.inputs = { { "image", PortKind::Colour, "scene-linear image" } };
        d.outputs = { { "image", PortKind::Colour, "the image x 2^stops" } };
        d.params = exposure_params().declarations();
        return d;
    }();
    return d;
}

bool
ExposureOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    ExposureSettings settings;
    if (!exposure_params().parse(params, settings, ctx))
        return false;
    if (settings.stops == 0.0f) {
        outputs = { inputs[0] }; // identity is free
        return true;
    }
    OIIO::ImageBuf dst;
    if (!exposure(dst, *inputs[0].image, settings, {}, ctx.nthreads))
        return ctx.fail(dst.geterror());
    outputs = { Item::colour(std::move(dst), inputs[0].colorspace) };
    return true;
}

} // namespace dfx
