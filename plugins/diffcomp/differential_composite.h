// SPDX-License-Identifier: Apache-2.0
// DifferentialComposite (paper §6, after Debevec 1998).
//
//   I_f = M ⊙ I_aug + (1 − M) ⊙ (I_aug + I − I_naug)      per pixel and channel
//
// I: the photo; I_aug / I_naug: renders with / without the droplets; M: droplet
// coverage in [0, 1] (first channel of its image). Where M = 0 and
// I_aug = I_naug the result is I itself, bit for bit (outside a render's traced
// footprint the photo passes through untouched).
#pragma once

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>

namespace dfx {

/// The parameters of DifferentialComposite (named as on the command line).
struct DifferentialCompositeSettings {
    /// Give the result an alpha channel A = M + (1 − M)·A_I (the droplets
    /// over the photo's own alpha; M where the photo has none). The colour
    /// stays the full composite, not premultiplied by it: A is a droplet
    /// matte for a compositor.
    bool alpha = false;
};
const ParamTable<DifferentialCompositeSettings>& differential_composite_params();

/// Working form: writes `dst` over `roi` (default: all of I). Returns false with
/// an error on `dst` when sizes or channel counts differ (naming both images).
/// With settings.alpha, `dst` has I's channels and an alpha channel (I's own
/// when it has one, else a new last channel "A").
bool differential_composite(OIIO::ImageBuf& dst, const OIIO::ImageBuf& I,
    const OIIO::ImageBuf& I_aug, const OIIO::ImageBuf& I_naug, const OIIO::ImageBuf& M,
    const DifferentialCompositeSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
OIIO::ImageBuf differential_composite(const OIIO::ImageBuf& I, const OIIO::ImageBuf& I_aug,
    const OIIO::ImageBuf& I_naug, const OIIO::ImageBuf& M,
    const DifferentialCompositeSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

/// True when the composite would return I unchanged: I_aug and I_naug are equal
/// bit for bit and M is 0 everywhere. The operator then passes I through.
bool differential_composite_is_identity(
    const OIIO::ImageBuf& I_aug, const OIIO::ImageBuf& I_naug, const OIIO::ImageBuf& M);

/// The registry entry (what the plugin exports).
class DifferentialCompositeOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
