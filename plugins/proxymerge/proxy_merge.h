// SPDX-License-Identifier: Apache-2.0
// Proxies of more than one surface (README.md beside this file).
//
// ProxyMask (`--proxymask`): limit a proxy to a painted region. Coverage
// becomes A·m with m the mask's first channel clamped to [0, 1] (a white-on-
// black PNG: 1 inside), and N = P = 0 where it becomes 0, so a plane, which
// covers the whole frame, becomes a flat leaf of the mask's outline.
//
// ProxyMerge (`--proxymerge`): the union of two proxies of one camera. Per
// pixel, the surface seen at the pixel centre gives N and P: the nearer one
// (smaller |P|, the camera at the origin) when it covers at least half the
// pixel, else the farther one if it covers more than the nearer one does.
// Coverage is the union A = A_near + (1 − A_near)·A_far, exact when at most
// one of the two has a silhouette in the pixel (the other covers it wholly or
// not at all) and a fair estimate when both do (it takes their covered parts
// as independent).
#pragma once

#include <string>

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// Neither operator has a parameter; the tables exist so both declare
/// themselves like every other operator.
struct ProxyMaskSettings { };
const ParamTable<ProxyMaskSettings>& proxy_mask_params();
struct ProxyMergeSettings { };
const ParamTable<ProxyMergeSettings>& proxy_merge_params();

struct ProxyMergeResult : Result {
    OIIO::ImageBuf proxy; ///< PROXY layout, the first input's metadata
    long covered = 0; ///< pixels with A > 0
    long from_second = 0; ///< ProxyMerge: covered pixels whose N, P come from the second input
};

/// The proxy limited to the mask (same size and data window as the proxy).
bool proxy_mask(ProxyMergeResult& out, const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& mask,
    const ProxyMaskSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
ProxyMergeResult proxy_mask(const OIIO::ImageBuf& proxy, const OIIO::ImageBuf& mask,
    const ProxyMaskSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

/// The union of two proxies made on one photo with one camera (dfx:hfov,
/// dfx:pitch, dfx:roll and dfx:world_from_camera must agree). The output keeps
/// the first input's dfx: metadata, adds the second's attributes the first
/// lacks, and joins their dfx:proxy descriptions with " + ".
bool proxy_merge(ProxyMergeResult& out, const OIIO::ImageBuf& first, const OIIO::ImageBuf& second,
    const ProxyMergeSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
ProxyMergeResult proxy_merge(const OIIO::ImageBuf& first, const OIIO::ImageBuf& second,
    const ProxyMergeSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class ProxyMaskOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

class ProxyMergeOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
