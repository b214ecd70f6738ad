// SPDX-License-Identifier: Apache-2.0
// The camera model shared by ProxyGeometry, droplet placement and the renderer
// (docs/design.md §1): a pinhole at the world origin, looking down −Z of camera
// space with +Y up; pitch (about camera +X, positive looks up) then roll (about
// the view axis) relate camera to world: world_from_camera = R_pitch · R_roll.
// Pixel coordinates are continuous: (0,0) is the top-left corner of the top-left
// pixel, the centre of pixel (i, j) is (i + 0.5, j + 0.5); y grows downwards.
#pragma once

#include <string>

#include <Imath/ImathMatrix.h>
#include <Imath/ImathVec.h>
#include <OpenImageIO/imageio.h>

namespace dfx {

/// m·v for a column-vector matrix stored as m[row][col]. (Imath's own `v * m`
/// treats v as a row vector; we keep textbook matrices and this one helper.)
inline Imath::V3d
apply(const Imath::M33d& m, const Imath::V3d& v)
{
    return Imath::V3d(m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
        m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
        m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z);
}

/// Pixel positions given to and returned by a Camera are those of the image
/// buffer (its data window, (0, 0) its top-left corner). The lens is the
/// display window's (docs/design.md §1, "Windows"): its centre is the centre
/// of the display window and the focal length comes from the display
/// window's width, so an overscan or a crop (data window ≠ display window)
/// sees the scene exactly as the full frame does.
struct Camera {
    int width = 0, height = 0; ///< the data window (the buffer)
    int full_width = 0, full_height = 0; ///< the display window
    /// Data-window origin − display-window origin, pixels (−16 for 16 pixels of overscan).
    double offset_x = 0, offset_y = 0;
    double hfov_radians = 0; ///< horizontal field of view of the display window
    double focal_pixels = 0; ///< (full_width/2) / tan(hfov/2)
    Imath::M33d world_from_camera; ///< rotation only (camera at the origin)
    Imath::M33d camera_from_world;

    /// Unit world-space direction of the ray through pixel position (px, py).
    Imath::V3d ray_direction(double px, double py) const;
    /// Project a world point; false when it is behind the camera.
    bool project(const Imath::V3d& p_world, double& px, double& py) const;
    /// World-space size of one pixel at distance `depth` along the view axis.
    double pixel_footprint(double depth) const { return depth / focal_pixels; }
    /// The world point of pixel position (px, py) at `depth` along the view axis.
    Imath::V3d point_at_depth(double px, double py, double depth) const;
    /// A position in display-window pixels (how users place things on the
    /// photo) as a position in the buffer, and back.
    double buffer_x(double display_x) const { return display_x - offset_x; }
    double buffer_y(double display_y) const { return display_y - offset_y; }
};

/// A thin lens centred on the camera's origin, in the lens plane z = 0 of
/// camera space (docs/design.md §1, "Depth of field"). The ray through pixel
/// position (px, py) and lens point ℓ passes through the point of the pinhole
/// ray at depth `focus` along the view axis, so a point at depth d is imaged as
/// a disc of radius focal_pixels·aperture·|1/focus − 1/d| pixels.
struct ThinLens {
    double aperture = 0; ///< lens radius, metres (focal length / (2 · f-number)); 0: pinhole
    double focus = 0; ///< focus distance along the view axis, metres
    bool enabled() const { return aperture > 0 && focus > 0; }
};

/// The lens ray of pixel position (px, py) through the lens point (lx, ly) of
/// the unit disc (scaled by the aperture): world origin and unit direction.
void lens_ray(const Camera& camera, const ThinLens& lens, double px, double py, double lx,
    double ly, Imath::V3d& origin, Imath::V3d& direction);

/// Radius in pixels of the circle of confusion of a point at `depth` metres.
double coc_radius_pixels(const Camera& camera, const ThinLens& lens, double depth);

/// Where the field of view came from, for messages and metadata.
enum class FovSource { Parameter, Exif, Default50mm };

/// Build the camera for an image of `width`×`height`. hfov: `hfov_degrees` if
/// > 0, else EXIF FocalLengthIn35mmFilm in `spec` (hfov = 2·atan(36 / 2f)),
/// else a 50 mm lens.
Camera make_camera(int width, int height, double hfov_degrees, const OIIO::ImageSpec* spec,
    double pitch_degrees, double roll_degrees, FovSource* source = nullptr);
/// The camera of an image with windows: its buffer is `spec`'s data window,
/// its lens the display window (spec.full_*), as Camera describes.
Camera make_camera(const OIIO::ImageSpec& spec, double hfov_degrees, double pitch_degrees,
    double roll_degrees, FovSource* source = nullptr);

/// Store the camera on an ImageSpec (dfx:hfov, dfx:pitch, dfx:roll in degrees)
/// and read it back, so later operators in a chain agree on it.
void set_camera_metadata(
    OIIO::ImageSpec& spec, double hfov_degrees, double pitch_degrees, double roll_degrees);
bool get_camera_metadata(
    const OIIO::ImageSpec& spec, double& hfov_degrees, double& pitch_degrees, double& roll_degrees);

// --- A camera placed in a scene (docs/design.md §1, "Scene pose") ----------
//
// A scene's own world (a DCC's: Blender, Maya, Houdini; +Y up, metres) holds
// the camera at `position`, turned by `world_from_camera`, which maps camera
// space (−Z forward, +Y up, +X right: DropletFX's and Blender's camera) to the
// scene. DropletFX's world is camera-centred (camera at the origin, +Y up,
// pitch and roll only), so the two differ by the camera's position and its
// yaw about +Y:
//     R_world_from_camera = R_y(yaw) · R_pitch · R_roll
//     scene_from_dfx      = [ R_y(yaw) | position ]
// (R_y(a) turns +Z towards +X by a). The scene's up axis stays up, so gravity
// (−Y) and the horizon mean the same in both.

struct CameraPose {
    double yaw_degrees = 0, pitch_degrees = 0, roll_degrees = 0;
    Imath::V3d position { 0, 0, 0 };
    /// The scene's world from DropletFX's camera-centred world (rigid,
    /// column-vector convention, m[row][col], translation in column 3).
    Imath::M44d scene_from_dfx() const;
    Imath::M44d dfx_from_scene() const;
    /// The rotation part of scene_from_dfx: R_y(yaw).
    Imath::M33d scene_from_dfx_rotation() const;
};

/// Split a rigid world_from_camera (m[row][col], column vectors, Y-up world)
/// into yaw, pitch, roll and position. The columns of its rotation must be
/// orthonormal within 1e-4 with determinant +1 (no scale, no mirror), the
/// bottom row (0, 0, 0, 1); at pitch ±90° the roll is taken as 0.
bool decompose_camera_pose(
    const Imath::M44d& world_from_camera, CameraPose& pose, std::string* why);
/// The world_from_camera of a pose (the inverse of decompose_camera_pose).
Imath::M44d world_from_camera(const CameraPose& pose);

/// dfx:world_from_camera: 16 floats, row-major m[row][col] of the column-vector
/// matrix (translation at elements 3, 7, 11), Y-up scene world, metres.
void set_pose_metadata(OIIO::ImageSpec& spec, const Imath::M44d& world_from_camera);
/// Read dfx:world_from_camera and decompose it. `present` is false (and the
/// result true, the pose identity) when the image has none; a malformed one,
/// or one whose pitch/roll disagree with dfx:pitch/dfx:roll by more than
/// 0.01°, is an error.
bool get_pose_metadata(
    const OIIO::ImageSpec& spec, CameraPose& pose, bool& present, std::string* why);

/// A camera file (JSON) in Blender's conventions, as scripts/blender/
/// export_camera.py writes it (docs/design.md §1, "Camera files"):
///   { "world_from_camera": 16 numbers (row-major) or 4 rows of 4,
///     "up": "z" (default, Blender's world) or "y",
///     "lens_mm": f, "sensor_width_mm": w, "sensor_height_mm": h,
///     "sensor_fit": "AUTO" | "HORIZONTAL" | "VERTICAL",
///     "resolution": [W, H] (optional: its aspect must be the photo's),
///     or "hfov_degrees" instead of lens and sensor }
/// A Z-up world is turned to Y-up by (x, y, z) → (x, z, −y) (dfx/mesh.h
/// MeshFrame). hfov follows Blender's sensor fit: AUTO fits the sensor width
/// to the larger image side, HORIZONTAL to the width, VERTICAL the sensor
/// height to the height. Shifted lenses, orthographic cameras and non-square
/// pixels are refused.
struct CameraFile {
    Imath::M44d world_from_camera; ///< Y-up scene world
    double hfov_degrees = 0; ///< for an image of the given size
};
bool read_camera_file(const std::string& path, int image_width, int image_height, CameraFile& out,
    std::string* error);

} // namespace dfx
