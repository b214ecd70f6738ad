// SPDX-License-Identifier: Apache-2.0
// Grain (`--grain`): give the rendered pixels of a composite the photo's noise.
//
// 1. Noise model, per colour channel c, from flat patches of the photo: in every
//    block×block block (no clipped value) a plane is fitted and removed; the
//    residual's variance v = Σe²/(N − 3) and mean level I are the block's. Blocks
//    are binned by level; per bin the noise variance is the median of v over the
//    blocks left after trimming those above `trim` × the estimate (textured
//    blocks), divided by the median/mean ratio (1 − 2/(9k))³ of a χ² with
//    k = N − 3 degrees of freedom. A weighted least-squares line over the bins
//    gives σ²_c(I) = a_c + b_c·I (weights n/v², the inverse variance of a sample
//    variance). The lag-1 autocorrelation ρ_c of the residuals (horizontal and
//    vertical, pooled over the kept blocks) measures the grain's size.
// 2. Synthesis: a unit Gaussian per pixel and channel from a hash of (x, y, c,
//    seed) — no RNG state, so any thread count gives the same bits — filtered by
//    the separable 3×3 kernel k⊗k, k = [β, 1, β]/sqrt(1 + 2β²), which keeps unit
//    variance and has lag-1 correlation 2β/(1 + 2β²) = ρ_c.
// 3. Only changed pixels (final ≠ photo in some channel) receive noise, of
//    variance max(0, σ²(I_f) − (1 − M)²·σ²(I)): the composite keeps (1 − M) of
//    the photo's own noise (plugins/diffcomp/differential_composite.h), so a
//    fully rendered pixel (M = 1) gets σ²(I_f) and a shadowed photo pixel
//    (M = 0) only what its new level lacks.
#pragma once

#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/result.h>

namespace dfx {

/// The parameters of Grain; the defaults are the command line's.
struct GrainSettings {
    int seed = 0; ///< noise seed: the same seed gives the same grain
    int block = 8; ///< flat-patch size, pixels
    int levels = 16; ///< signal-level bins of the fit
    int min_blocks = 8; ///< blocks a level bin needs
    double trim = 2.5; ///< blocks with variance above trim × the bin's estimate are texture
    bool correlate = true; ///< match the photo's lag-1 autocorrelation (else white grain)
};
const ParamTable<GrainSettings>& grain_params();

/// One signal-level bin of a channel's noise measurement.
struct GrainLevel {
    double level = 0; ///< mean signal of its kept blocks
    double variance = 0; ///< noise variance
    long blocks = 0; ///< blocks kept
};

/// A channel's noise model σ²(I) = a + b·I and grain correlation.
struct GrainChannel {
    double a = 0, b = 0;
    double rho = 0; ///< lag-1 autocorrelation of the photo's noise
    double beta = 0; ///< the synthesis kernel's side weight
    std::vector<GrainLevel> levels;
    double variance(double I) const { return std::max(0.0, a + b * I); }
};

struct GrainResult : Result {
    OIIO::ImageBuf image; ///< the composite with grain on its changed pixels
    std::vector<GrainChannel> channels; ///< one per colour channel
    long changed = 0; ///< pixels that received grain
};

/// Step 1 alone: the photo's noise model, one entry per colour channel (alpha
/// excluded). Warnings (a channel without flat patches) go to `report`.
std::vector<GrainChannel> estimate_grain(
    const OIIO::ImageBuf& photo, const GrainSettings& settings, Result& report);

/// Step 2 alone: the unit-variance grain value of pixel (x, y), channel c.
double grain_value(int x, int y, int c, int seed, double beta);

/// The side weight β of k = [β, 1, β] whose separable filter has lag-1
/// correlation ρ (|ρ| clamped to 0.7; the largest reachable is 1/√2).
double grain_beta(double rho);

/// Working form: `photo` (the original), `final` (the composite) and `M`
/// (droplet coverage, first channel) of the same size. Whole images only.
bool grain(GrainResult& out, const OIIO::ImageBuf& photo, const OIIO::ImageBuf& final_image,
    const OIIO::ImageBuf& M, const GrainSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);
/// Returning form.
GrainResult grain(const OIIO::ImageBuf& photo, const OIIO::ImageBuf& final_image,
    const OIIO::ImageBuf& M, const GrainSettings& settings = {}, OIIO::ROI roi = {},
    int nthreads = 0);

class GrainOp final : public Operator {
public:
    const OpDecl& decl() const override;
    bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const override;
};

} // namespace dfx
