// SPDX-License-Identifier: Apache-2.0
// Droplet geometry shared by --resting, --hanging and the benchmarks: the
// proxy surface sampled at sub-pixel positions, the resting-droplet mesher
// (height field → one closed mesh per droplet) and the hanging-droplet model
// (paper §5.1). World frame, metres, +Y up (DESIGN.md §2).
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/mesh.h>
#include <dfx/operator.h>

namespace dfx {

/// The PROXY image (N.X,N.Y,N.Z,P.X,P.Y,P.Z,A + camera metadata) as a surface
/// that can be sampled anywhere in pixel coordinates.
class ProxySurface {
public:
    /// Reads the channels by name and the camera from dfx:hfov/pitch/roll.
    bool init(const OIIO::ImageBuf& proxy, std::string* error);
    /// Surface point and unit normal under pixel position (px, py) (continuous
    /// coordinates, pixel centres at +0.5). Each of the 4 surrounding pixel
    /// centres with coverage ≥ min_coverage contributes the intersection of the
    /// camera ray through (px, py) with its tangent plane (exact for planes),
    /// blended with renormalised bilinear weights. False when none is covered.
    bool sample(double px, double py, Imath::V3d& position, Imath::V3d& normal,
        double min_coverage = 0.5) const;
    float coverage(int x, int y) const { return m_A[size_t(y) * m_width + x]; }
    Imath::V3d position_at(int x, int y) const;
    Imath::V3d normal_at(int x, int y) const;
    const Camera& camera() const { return m_camera; }
    int width() const { return m_width; }
    int height() const { return m_height; }

private:
    int m_width = 0, m_height = 0;
    Camera m_camera;
    std::vector<float> m_N, m_P, m_A;
};

// ---------------------------------------------------------------------------
// Resting droplets
// ---------------------------------------------------------------------------

struct RestingMeshOptions {
    int cell = 0; ///< cage grid step in pixels (0 = auto)
    float cells_per_radius = 8.0f; ///< auto: cell = round(d_max / this), d_max ≈ peak / aspect
    int max_vertices = 20000; ///< per droplet: the cell grows to stay below
    float min_coverage = 0.5f; ///< proxy coverage needed under every droplet pixel
    float contour_sigma = 0.7f; ///< blur (px) of the droplet mask for the sub-pixel contour
    float lift = 0.0f; ///< offset of the whole droplet along the normal, pixels
    /// Rescale each droplet's heights so the mesh volume equals the height-field
    /// integral Σ h·s·A_pixel (a coarse cage's linear interpolation under-fills
    /// the curved cap); the factor is clamped to [0.8, 1.25].
    bool preserve_volume = true;
    ProgressFn progress;
};

struct RestingMeshReport {
    int droplets = 0; ///< meshes made
    int off_proxy = 0; ///< droplets skipped: (partly) outside the proxy
    int coarsened = 0; ///< droplets whose cell was enlarged by max_vertices
    std::vector<int> skipped_labels;
    double height_integral = 0; ///< Σ_pixels h·s·A_pixel of the meshed droplets, m³
    double worst_volume_factor = 1; ///< height rescale furthest from 1 (preserve_volume)
};

/// One closed, outward mesh per label of the height field (channels
/// `height,label`, heights in pixels along the proxy normal). The top surface
/// is a grid over the droplet's nodes with a marching-squares contact line at
/// sub-pixel precision; the base shares the contour and follows the proxy.
/// Heights are scaled by the pixel footprint at the droplet's mean depth.
bool build_resting_meshes(const OIIO::ImageBuf& heightfield, const ProxySurface& proxy,
    const RestingMeshOptions& options, MeshList& meshes, RestingMeshReport* report,
    std::string* error, int nthreads = 0);

// ---------------------------------------------------------------------------
// Hanging droplets (paper §5.1)
// ---------------------------------------------------------------------------

/// One placement: pixel position of the attachment, radius in pixels, ε, and
/// the resolution of the model (m slices, n levels).
struct HangingPlacement {
    double x = 0, y = 0, radius = 10, epsilon = 1.6;
    int slices = 32, levels = 16;
};

/// DESIGN.md §3: r_i = w_i·|(r/π)·asin(2 cos α − 1) − r/2|, w_i = 1 + (ε − 1) cos α,
/// α the polar angle from the apex (α = π/2 at the attachment ring).
double hanging_level_radius(double r, double alpha, double epsilon);

/// The model in world units: attachment centre `attach`, ring radius r
/// (metres), ring perpendicular to gravity (world −Y), apex at depth r below
/// the ring. m·n + 1 vertices: n rings of m (level i at α_i = (π/2)(n−i+1)/n,
/// depth r·cos α_i, radius r_i) and the apex; closed at the ring by a flat cap
/// (no extra vertex). Contact vertices = the ring; crease edges = the ring.
/// False (with `why`) for ε outside [1, 2], m < 3 or n < 1.
bool build_hanging_mesh(const Imath::V3d& attach, double r, double epsilon, int slices, int levels,
    TriangleMesh& mesh, std::string* why);

} // namespace dfx
