// SPDX-License-Identifier: Apache-2.0
// HangingDropletGen (`--hanging FILE`, paper §5.1): droplets hanging under the
// proxy at listed pixels. The model is dfx::build_hanging_mesh
// (hanging_mesh.h); this file reads placements and places them.
#pragma once

#include <string>
#include <vector>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/proxy_surface.h>
#include <dfx/result.h>

#include "hanging_mesh.h"

namespace dfx {

/// One placement: the pointed pixel position, size (radius in pixels, or
/// volume in mm³ when > 0, attach=hang only), ε (bell profile) and the
/// resolution of the model (m slices, n levels).
struct HangingPlacement {
    double x = 0, y = 0, radius = 10, epsilon = 1.6;
    double volume = 0; ///< mm³ (= µL); 0: from radius (equal-volume sphere)
    int slices = 32, levels = 16;
};

/// The largest radius a placement may have, in pixels (times radius_scale it
/// may reach 1000 × this): beyond it the mesh would overflow float.
constexpr double k_max_hanging_radius_px = 1e5;

/// How a placement attaches. hang (default): search down the image from the
/// pointed pixel for an underside of the proxy, hang a Young–Laplace pendant
/// drop whose top is the wetted patch on the proxy. surface / centre (the
/// former modes, paper §5.1 bell with a flat cap): the ring at the pointed
/// pixel's proxy point, shifted by r along the normal's horizontal part
/// (surface) or centred on it (centre).
enum class HangingAttach { Hang, Surface, Centre };

/// The parameters of HangingDropletGen (hanging_params() binds them).
struct HangingSettings {
    std::string placements; ///< file (.json/.csv) or inline list (the positional argument)
    double epsilon = 1.6; ///< ε for entries without one
    int m = 32; ///< radial slices for entries without them
    int n = 16; ///< levels for entries without them
    double radius_scale = 1.0; ///< multiplies every radius
    double min_coverage = 0.5; ///< proxy coverage required at the pixel
    HangingAttach attach = HangingAttach::Hang;
    double search = 80; ///< hang: pixels searched downwards for an underside
    double max_tilt = 70; ///< hang: an underside's normal within this many degrees of straight down
    double contact_angle = 110; ///< hang: degrees, through the water, at the contact line
    double capillary_length = 2.7; ///< hang: mm (water at 20 °C)
    int cap_rings = 4; ///< hang: rings of the wetted patch
};
const ParamTable<HangingSettings>& hanging_params();
/// ε, m, n of the settings as the defaults of a placement.
HangingPlacement default_placement(const HangingSettings& settings);

/// Parse placements from a .json file, a .csv file, or inline text
/// "x,y,radius[,epsilon[,m,n]];x,y,radius..." (anything that is not an
/// existing file). Missing ε, m, n take `defaults`. False with `error` naming
/// the file and entry for a malformed entry, a radius ≤ 0 or ε outside [1, 2].
bool read_hanging_placements(const std::string& source, const HangingPlacement& defaults,
    std::vector<HangingPlacement>& placements, std::string* error);

/// The memory the meshes of `placements` take (checked against the memory
/// budget, dfx/budget.h, before any is built).
double hanging_meshes_bytes(const std::vector<HangingPlacement>& placements);

struct HangingReport {
    int made = 0;
    int skipped = 0; ///< placements outside the image or the proxy (one warning each)
    double max_bond = 0; ///< hang: largest Bond number (R/ℓ)² of the drops made
    double max_search = 0; ///< hang: largest distance searched down (pixels)
};

struct HangingResult : MeshResult {
    HangingReport report;
};

/// The building block: one mesh per placement on the proxy, appended to
/// out.meshes. attach=hang: a pointed pixel outside the image or off the
/// proxy, no underside within `search` pixels below it, or a drop too large
/// to hang (volume above the static pendant limit) is an error naming the
/// placement. attach=surface/centre: placements outside the image or the
/// proxy are skipped with a warning; ε outside [1, 2] is an error.
bool make_hanging_droplets(HangingResult& out, const std::vector<HangingPlacement>& placements,
    const ProxySurface& proxy, const HangingSettings& settings = {});

/// attach=hang alone (make_hanging_droplets calls it for that mode).
bool make_pendant_droplets(HangingResult& out, const std::vector<HangingPlacement>& placements,
    const ProxySurface& proxy, const HangingSettings& settings);

/// Working form: read settings.placements and place them on `proxy_image`
/// (PROXY layout with camera metadata). A ROI is not supported (placements are
/// pixel positions of the whole image): a defined one is an error.
bool hanging_droplets(HangingResult& out, const OIIO::ImageBuf& proxy_image,
    const HangingSettings& settings, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
HangingResult hanging_droplets(const OIIO::ImageBuf& proxy_image, const HangingSettings& settings,
    OIIO::ROI roi = {}, int nthreads = 0);

class HangingDropletGenOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
