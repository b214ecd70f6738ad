// SPDX-License-Identifier: Apache-2.0
// The PROXY image (dfx/layouts.h) as a surface that can be sampled anywhere in
// pixel coordinates: what RestingDroplets and HangingDropletGen place their
// droplets on. World frame, metres, +Y up (docs/design.md §1).
#pragma once

#include <string>
#include <vector>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

#include <dfx/camera.h>
#include <dfx/mesh.h>

namespace dfx {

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
    /// The camera's pose in a scene (dfx:world_from_camera), or null. Meshes
    /// placed on the proxy are made in DropletFX's world and handed on in the
    /// scene's (to_scene).
    const CameraPose* pose() const { return m_posed ? &m_pose : nullptr; }
    /// Move meshes made on this proxy into the scene's world (no-op without a pose).
    void to_scene(MeshList& meshes) const;
    int width() const { return m_width; }
    int height() const { return m_height; }

private:
    int m_width = 0, m_height = 0;
    Camera m_camera;
    CameraPose m_pose;
    bool m_posed = false;
    std::vector<float> m_N, m_P, m_A;
};

} // namespace dfx
