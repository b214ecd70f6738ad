// SPDX-License-Identifier: Apache-2.0
// GlassTemplate, the 3-D half: water droplets (a height field) on a window
// pane, seen by a pinhole camera and refracting a background plane behind the
// glass (paper §7, Fig. 14(d)).
//
// Scene, in camera space (the pane is parallel to the image plane, so pitch
// and roll play no part), in PIXEL units: the camera at the origin looks down
// −Z with focal length f pixels; the glass is the plane z = −f (so one pixel
// of the image is one unit on the glass, whatever the glass distance D in
// metres); the background is the plane z = −f·(D + B)/D (B metres behind the
// glass), textured so that looking straight through clear glass shows the
// background image unchanged. Only the ratio B/D matters.
//
// A droplet is the surface z = −f + h(u, v) over the glass point of pixel
// position (u, v), h in pixels (StrokeToHeightfield's units); its normal is
// n ∝ (−∂h/∂u, +∂h/∂v, 1) (image v grows downwards, camera y upwards). A
// camera ray through (px, py) at height η above the glass is over the glass
// point c + (p − c)(1 − η/f); the first root of η = h(…) from the top is found
// by marching at ≤ 0.25 px steps and bisection.
//
// At the hit: exact unpolarised Fresnel (air → water, IOR 1.333 default),
// reflection of the lights, refraction into the water, straight to the base
// of the droplet on the glass; leaving through the thin pane (parallel faces,
// so water → air overall, again exact Fresnel; total internal reflection past
// 48.6°); the transmitted ray hits the background plane, read bilinearly.
//   L = R₁·L_refl(r) + (1 − R₁)·[(1 − R₂)·L_bg + R₂·L_room(t₁')]  (TIR: R₂ = 1)
//   L_refl(r) = L_room(r) + Σ_lights L_i·disc(r; direction_i, radius_i)   (key, fill)
// L_room is uniform, or a lat-long panorama when one is given. Internal
// reflections are not followed further: R₂ (and TIR) light sees L_room in the
// direction mirrored at the base.
// The clear pane itself is an ideal window (no reflection), so pixels no
// droplet reaches keep the base image bit for bit.
#pragma once

#include <functional>

#include <Imath/ImathVec.h>
#include <OpenImageIO/imagebuf.h>

namespace dfx {
namespace glass {

struct PaneScene {
    double focal_pixels = 0; ///< f = (W/2)/tan(hfov/2), W the display window's width
    /// The optical centre in buffer pixels: the display window's centre
    /// (docs/design.md §1, "Windows"); unset, the buffer's centre.
    bool has_centre = false;
    double centre_x = 0, centre_y = 0;
    double glass_distance = 0.6; ///< D, metres
    double background_distance = 4.0; ///< B, metres behind the glass
    double ior = 1.333; ///< water
    Imath::V3d key_direction { -0.45, 0.55, 1.0 }; ///< towards the key light, camera space
    Imath::V3f key_radiance { 6.0f, 5.8f, 5.5f }; ///< scene-linear radiance of the key disc
    double key_radius_degrees = 4.0; ///< angular radius of the key light
    /// A second disc light (fill / rim), off while its radiance is 0.
    Imath::V3d fill_direction { 0.6, -0.25, 1.0 };
    Imath::V3f fill_radiance { 0.0f, 0.0f, 0.0f };
    double fill_radius_degrees = 10.0;
    Imath::V3f room_radiance { 0.02f, 0.02f, 0.025f }; ///< uniform room behind the camera
    /// Optional lat-long panorama (scene-linear float, latlong.h convention,
    /// camera space = world: the camera looks at −Z, the seam) replacing the
    /// uniform room: seen in reflections and by light reflected inside.
    const OIIO::ImageBuf* environment = nullptr;
    double environment_scale = 1.0;
    double environment_yaw_degrees = 0.0;
    int samples_per_axis = 3; ///< stratified jittered sub-pixel samples
    uint64_t seed = 1;
};

/// What one camera sample sees; for tests.
struct PaneSample {
    bool hit = false;
    double height = 0; ///< η at the hit, pixels
    Imath::V2d glass_uv; ///< glass point under the hit
    Imath::V3d normal; ///< unit, camera space
    double reflectance_in = 0; ///< R₁
    double reflectance_out = 0; ///< R₂ (1 for TIR)
    Imath::V2d background_uv; ///< where the transmitted ray meets the background (pixels)
    Imath::V3d internal_direction; ///< the ray in the water mirrored at the base (R₂ light)
};

/// Trace one camera ray through continuous pixel position (px, py) against
/// the height field `height` (1 channel, pixels). `max_height` bounds h.
PaneSample trace_pane_sample(
    const OIIO::ImageBuf& height, float max_height, const PaneScene& scene, double px, double py);

/// Render the droplets over `base`: pixels a droplet can reach (the droplet
/// footprint dilated by the parallax f·… bound) are supersampled; a sample
/// that misses every droplet takes the base pixel; a pixel where all samples
/// miss keeps the base pixel exactly. `background` is what refraction reads
/// (the clear view behind the glass). Writes `final` (channels of `base`) and
/// `coverage` (1 channel: fraction of samples that hit a droplet).
bool render_pane(OIIO::ImageBuf& final_image, OIIO::ImageBuf& coverage,
    const OIIO::ImageBuf& height, const OIIO::ImageBuf& background, const OIIO::ImageBuf& base,
    const PaneScene& scene, const std::function<void(double)>& progress, int nthreads = 0);

} // namespace glass
} // namespace dfx
