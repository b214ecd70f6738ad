// SPDX-License-Identifier: Apache-2.0
// The resting-droplet mesher of RestingDroplets: height field → one closed
// mesh per droplet, placed on the proxy surface (docs/design.md §8.2). World
// frame, metres, +Y up (docs/design.md §1).
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/mesh.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>
#include <dfx/proxy_surface.h>
#include <dfx/result.h>

namespace dfx {

/// The parameters of RestingDroplets (resting_params() binds them).
struct RestingSettings {
    int cell = 0; ///< cage grid step in pixels (0 = auto)
    float cells_per_radius = 8.0f; ///< auto: cell = round(d_max / this), d_max ≈ peak / aspect
    int max_vertices = 20000; ///< per droplet: the cell grows to stay below
    float min_coverage = 0.5f; ///< proxy coverage needed under every droplet pixel
    float contour_sigma = 0.7f; ///< blur (px) of the droplet mask for the sub-pixel contour
    /// Rescale each droplet's heights so the mesh volume equals the height-field
    /// integral Σ h·s·A_pixel (a coarse cage's linear interpolation under-fills
    /// the curved cap); the factor is clamped to [0.8, 1.25].
    bool preserve_volume = true;
    float lift = 0.0f; ///< offset of the whole droplet along the normal, pixels
    ProgressFn progress; ///< not a parameter
};
const ParamTable<RestingSettings>& resting_params();

struct RestingReport {
    int droplets = 0; ///< meshes made
    int off_proxy = 0; ///< droplets skipped: (partly) outside the proxy
    int coarsened = 0; ///< droplets whose cell was enlarged by max_vertices
    std::vector<int> skipped_labels;
    double height_integral = 0; ///< Σ_pixels h·s·A_pixel of the meshed droplets, m³
    double worst_volume_factor = 1; ///< height rescale furthest from 1 (preserve_volume)
};

struct RestingResult : MeshResult {
    RestingReport report;
};

/// The mesher: one closed, outward mesh per label of the height field
/// (HEIGHTFIELD layout, heights in pixels along the proxy normal), appended to
/// out.meshes in label order. The top surface is a grid over the droplet's
/// nodes with a marching-squares contact line at sub-pixel precision; the base
/// shares the contour and follows the proxy. Heights are scaled by the pixel
/// footprint at the droplet's mean depth. Errors (a height field of another
/// layout, size or unit) on `out`; skipped droplets are counted in the report
/// and warned about.
bool build_resting_meshes(RestingResult& out, const ProxySurface& proxy,
    const OIIO::ImageBuf& heightfield, const RestingSettings& settings = {}, int nthreads = 0);

} // namespace dfx
