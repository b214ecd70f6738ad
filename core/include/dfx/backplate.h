// SPDX-License-Identifier: Apache-2.0
// The photo as what surrounds the scene in the camera's frame
// (plugins/dropletrender/README.md "Backplate", plugins/photoenv/README.md):
// a direction inside the photo's frame sees what the camera saw in that
// direction — the photo, its background taken as far away. DropletRender uses
// it for camera paths that leave the droplets, PhotoEnv to make a panorama of
// the photo. Lookups are averaged over a cone (a 2×2 box pyramid of the photo,
// trilinear between its levels) and fade out over a border inside the frame's
// edges.
#pragma once

#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <Imath/ImathVec.h>

#include <dfx/camera.h>

namespace dfx {

class Backplate {
public:
    /// The photo's first three channels (scene-linear float, the camera's
    /// buffer) and its pyramid. Non-finite or negative values read as 0.
    void load(const OIIO::ImageBuf& photo);
    bool empty() const { return m_levels.empty(); }

    /// The photo's radiance seen along unit world direction `dir` from the
    /// camera, averaged over a cone of angular radius `radius` (radians), and
    /// its weight in [0, 1]: 1 well inside the frame, falling to 0 over the
    /// border (`border`, a fraction of the shorter side), 0 outside or behind.
    float lookup(const Camera& camera, const Imath::V3f& dir, float radius, Imath::V3f& L) const;

    static constexpr float border = 0.04f;

private:
    struct Level {
        int width = 0, height = 0;
        std::vector<float> rgb;
        /// Bilinear at buffer position (x, y) of level 0's pixels, clamped.
        Imath::V3f bilinear(double x, double y, double scale) const;
    };
    std::vector<Level> m_levels; // [0] is the photo
};

} // namespace dfx
