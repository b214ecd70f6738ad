// SPDX-License-Identifier: Apache-2.0
// DofEstimate (`--dofestimate`): the photo's depth of field, measured.
//
// 1. Local blur at edges, by the re-blur gradient ratio: the photo's luminance
//    Y is blurred again with a known Gaussian σ0 (Y_r); at an edge pixel (a
//    local maximum of |∇Y| across the edge) the ratio R = |∇Y| / |∇Y_r| falls
//    as the edge's own blur grows. R is turned into the radius r of a uniform
//    disc (the thin lens's circle of confusion, docs/design.md §1 "Depth of
//    field") by a table computed from the 1-D model of that edge: a step at a
//    sub-pixel position, pixel-integrated, blurred by the disc's line spread
//    function, re-blurred by the same discrete Gaussian, central differences
//    (disc_gradient_ratio; README.md "Calibration").
// 2. The edges are binned by inverse depth u = 1/d (d along the view axis, from
//    the proxy's P and camera); a bin's blur is the median of its edges' r.
// 3. Fit per bin i, weighted by its edge count,
//        r_i ≈ sqrt(K² (u_i − u_f)² + c0²),     K = focal_pixels · A
//    (the thin-lens circle of confusion K·|1/d_f − 1/d| of camera.h, with an
//    in-focus floor c0): u_f by a search over inverse depth, K² and c0² by
//    linear least squares for each u_f, then Gauss-Newton on the three.
//    focus d_f = 1/u_f, lens radius A = K / focal_pixels (metres).
// Output: the proxy with dfx:focus_distance, dfx:lens_aperture (lens radius),
// dfx:dof_residual (rms of the fit, pixels), dfx:dof_floor (c0, pixels).
#pragma once

#include <optional>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// The parameters of DofEstimate; the defaults are the command line's.
struct DofEstimateSettings {
    double sigma0 = 1.5; ///< re-blur Gaussian σ0, pixels
    double edge = 0.02; ///< edge threshold: |∇Y| per pixel over the mean luminance
    int bins = 12; ///< inverse-depth bins
    int min_edges = 40; ///< edges a bin needs to count
    double sharp = 0.5; ///< pixels: blur below this in every bin = a sharp photo
    double max_radius = 24; ///< largest disc radius measured, pixels
    std::optional<double> focus; ///< metres: fix the focus distance (fit the aperture)
    std::optional<double> aperture; ///< metres (lens radius): fix it (fit the focus)
};
const ParamTable<DofEstimateSettings>& dof_estimate_params();

/// One inverse-depth bin of edge measurements.
struct DofBin {
    double depth_near = 0, depth_far = 0; ///< metres, the bin's range
    double u = 0; ///< mean inverse depth of its edges, 1/m
    long edges = 0;
    double radius = 0; ///< median disc radius, pixels
    double mad = 0; ///< median absolute deviation of the radius, pixels
};

/// The thin-lens fit.
struct DofFit {
    bool valid = false; ///< focus and aperture were determined (metadata written)
    bool sharp = false; ///< the photo is sharp at every depth: aperture 0
    double focus = 0; ///< metres along the view axis
    double aperture = 0; ///< lens radius, metres
    double K = 0; ///< focal_pixels · aperture, pixels · metres
    double floor = 0; ///< in-focus blur c0, pixels
    double residual = 0; ///< weighted rms of r_i − model, pixels
};

struct DofEstimateResult : Result {
    OIIO::ImageBuf proxy; ///< the proxy with the lens metadata (a copy)
    std::vector<DofBin> bins; ///< the bins with enough edges, near to far
    DofFit fit;
    long edges = 0; ///< edge pixels measured
};

/// The calibration model: R = |∇Y| / |∇Y_r| at the edge pixel of a straight
/// step edge blurred by a uniform disc of `radius` pixels (its line spread
/// function, pixel-integrated), re-blurred by the discrete Gaussian σ0 of
/// core/include/dfx/blur.h, central differences, mean over 8 sub-pixel edge
/// positions. Decreasing in radius (flat below half a pixel).
double disc_gradient_ratio(double radius, double sigma0);

/// The fit of step 3 on given bins (exposed for tests). `focus` / `aperture`
/// fix that quantity when set. `camera_focal_pixels` converts K to A.
DofFit fit_thin_lens(const std::vector<DofBin>& bins, double focal_pixels,
    std::optional<double> focus = {}, std::optional<double> aperture = {},
    bool* focus_at_limit = nullptr);

/// Working form: `photo` (colour, scene-linear) and `proxy` (PROXY layout with
/// camera metadata) of the same size. Whole images only (no ROI).
bool dof_estimate(DofEstimateResult& out, const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const DofEstimateSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);
/// Returning form.
DofEstimateResult dof_estimate(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& proxy,
    const DofEstimateSettings& settings = {}, OIIO::ROI roi = {}, int nthreads = 0);

class DofEstimateOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
