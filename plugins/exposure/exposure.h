// SPDX-License-Identifier: Apache-2.0
// Exposure (`--exposure`), the worked example of docs/adding-an-operator.md:
// every colour channel of a scene-linear image times 2^stops (alpha untouched).
#pragma once

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>

namespace dfx {

/// The parameters of Exposure; the defaults are the command line's.
struct ExposureSettings {
    float stops = 0.0f; ///< photographic stops: ×2 per stop, 0 = unchanged
};
const ParamTable<ExposureSettings>& exposure_params();

/// Working form: dst = src · 2^stops over `roi` (default: all of src), the
/// alpha channel copied. Errors on dst.
bool exposure(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src,
    const ExposureSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
OIIO::ImageBuf exposure(const OIIO::ImageBuf& src, const ExposureSettings& settings = {},
    OIIO::ROI roi = {}, int nthreads = 0);

class ExposureOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
