// SPDX-License-Identifier: Apache-2.0
// RestingDroplets (`--resting`, docs/design.md §8.2): height field (from
// --heightfield) + proxy → one closed, outward triangle mesh per droplet,
// placed on the proxy surface (paper §5.2 "we convert the height map to mesh
// models"). The meshing itself is build_resting_meshes (resting_mesh.h).
#pragma once

#include <dfx/operator.h>

#include "resting_mesh.h"

namespace dfx {

/// Working form: the meshes of every droplet of `heightfield` on the proxy
/// `proxy_image` (PROXY layout with camera metadata), in label order. A ROI is
/// not supported (droplets are meshed whole): a defined one is an error.
bool resting_droplets(RestingResult& out, const OIIO::ImageBuf& proxy_image,
    const OIIO::ImageBuf& heightfield, const RestingSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);
/// Returning form.
RestingResult resting_droplets(const OIIO::ImageBuf& proxy_image, const OIIO::ImageBuf& heightfield,
    const RestingSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class RestingDropletsOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
