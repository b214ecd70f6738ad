// SPDX-License-Identifier: Apache-2.0
// HangingDropletGen (`--hanging FILE`, paper §5.1): droplets hanging under the
// proxy at listed pixels. The model is dfx::build_hanging_mesh
// (hanging_mesh.h); this file reads placements and places them.
#pragma once

#include <string>
#include <vector>

#include <dfx/operator.h>
#include <dfx/proxy_surface.h>

#include "hanging_mesh.h"

namespace dfx {

/// Parse placements from a .json file, a .csv file, or inline text
/// "x,y,radius[,epsilon[,m,n]];x,y,radius..." (anything that is not an
/// existing file). Missing ε, m, n take `defaults`. False with `error` naming
/// the file and entry for a malformed entry, a radius ≤ 0 or ε outside [1, 2].
bool read_hanging_placements(const std::string& source, const HangingPlacement& defaults,
    std::vector<HangingPlacement>& placements, std::string* error);

struct HangingOptions {
    HangingPlacement defaults; ///< ε, m, n for entries without them
    double radius_scale = 1.0;
    double min_coverage = 0.5;
    bool attach_surface = true; ///< shift the ring centre by r·n_horizontal (tangent to a wall)
};

struct HangingReport {
    int made = 0;
    std::vector<std::string> skipped; ///< one message per placement skipped
};

/// Place one mesh per placement on the proxy. Placements outside the image or
/// the proxy are skipped (reported); ε outside [1, 2] is an error.
bool make_hanging_droplets(const std::vector<HangingPlacement>& placements,
    const ProxySurface& proxy, const HangingOptions& options, MeshList& meshes,
    HangingReport* report, std::string* error);

class HangingDropletGenOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
