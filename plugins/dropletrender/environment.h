// SPDX-License-Identifier: Apache-2.0
// The environment light of DropletRender: the rescaled lat-long panorama
// (docs/design.md §1 convention, dfx/latlong.h) with a bilinear lookup, its 9 SH
// irradiance coefficients, and the sun as a small disc of radiance
// L_sun = E_sun / Ω_sun for rays that escape towards it.
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

#include <Imath/ImathMatrix.h>
#include <Imath/ImathVec.h>

#include <dfx/sh9.h>

namespace dfx::render {

using V3f = Imath::V3f;

class EnvironmentMap {
public:
    /// Copy the first three channels of `pano` (scene-linear float). Texels
    /// that are NaN, ±Inf or negative are replaced by 0 and counted, so a
    /// broken panorama can never put a NaN into a render.
    bool load(const OIIO::ImageBuf& pano, std::string* error);
    size_t bad_texels() const { return m_bad_texels; }
    int width() const { return m_width; }
    int height() const { return m_height; }

    /// Radiance seen along unit world direction `d`, averaged over a cone of
    /// angular radius `radius` (radians): bilinear on the full map for a
    /// point (radius 0), trilinear between the levels of a solid-angle
    /// weighted 2×2 box pyramid whose texels match the cone's diameter.
    V3f lookup(const V3f& d, float radius = 0.0f) const;

    /// Turn the panorama about +Y (dfx/latlong.h: a texel seen at d without
    /// yaw is seen at R_y(yaw)·d with it); lookup() then reads direction
    /// pano_from_world()·d of the map.
    void set_yaw(double yaw_radians);
    double yaw() const { return m_yaw; }
    /// R_y(−yaw): world directions to the map's own frame (in which its SH
    /// and bright-light directions are given).
    const Imath::M33d& pano_from_world() const { return m_pano_from_world; }

    /// The 9 SH coefficients of the sanitised map (core sh9_project: every
    /// texel integrated exactly, docs/design.md §3).
    bool project_sh9(Sh9& coeffs, std::string* error) const;

private:
    double m_yaw = 0;
    Imath::M33d m_pano_from_world; // identity
    struct Level {
        int width = 0, height = 0;
        std::vector<float> texels; // RGB, row 0 = +Y
        V3f texel(int x, int y) const
        {
            const float* p = &texels[3 * (size_t(y) * width + x)];
            return V3f(p[0], p[1], p[2]);
        }
        V3f bilinear(double s, double t) const;
    };
    V3f texel(int x, int y) const { return m_levels[0].texel(x, y); }
    void build_pyramid();
    int m_width = 0, m_height = 0;
    std::vector<Level> m_levels; // [0] is the map itself
    size_t m_bad_texels = 0;
};

} // namespace dfx::render
