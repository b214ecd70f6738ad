// SPDX-License-Identifier: Apache-2.0
// RestingDroplets (`--resting`): height field (from --heightfield) + proxy →
// one closed, outward triangle mesh per droplet, placed on the proxy surface
// (paper §5.2 "we convert the height map to mesh models"). The meshing itself
// is dfx::build_resting_meshes (resting_mesh.h).
#pragma once

#include "resting_mesh.h"
#include <dfx/operator.h>

namespace dfx {

class RestingDropletsOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
