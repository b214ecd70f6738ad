// SPDX-License-Identifier: Apache-2.0
#include <dfx/camera.h>

#include <cmath>

#include <dfx/latlong.h>

namespace dfx {

Imath::V3d
Camera::ray_direction(double px, double py) const
{
    // Camera space: x right, y up, looking down −Z.
    // Display-window position: the buffer's plus the data window's offset.
    const double dx = px + offset_x, dy = py + offset_y;
    const Imath::V3d d_camera(dx - 0.5 * full_width, 0.5 * full_height - dy, -focal_pixels);
    return apply(world_from_camera, d_camera).normalized();
}

Imath::V3d
Camera::point_at_depth(double px, double py, double depth) const
{
    const Imath::V3d dx = ray_direction(px, py);
    const Imath::V3d axis = apply(world_from_camera, Imath::V3d(0, 0, -1));
    return dx * (depth / dx.dot(axis));
}

bool
Camera::project(const Imath::V3d& p_world, double& px, double& py) const
{
    const Imath::V3d p_camera = apply(camera_from_world, p_world);
    if (p_camera.z >= 0.0)
        return false;
    const double scale = focal_pixels / -p_camera.z;
    px = 0.5 * full_width + p_camera.x * scale - offset_x;
    py = 0.5 * full_height - p_camera.y * scale - offset_y;
    return true;
}

Camera
make_camera(int width, int height, double hfov_degrees, const OIIO::ImageSpec* spec,
    double pitch_degrees, double roll_degrees, FovSource* source)
{
    Camera cam;
    cam.width = cam.full_width = width;
    cam.height = cam.full_height = height;
    FovSource from = FovSource::Default50mm;
    double focal_35mm = 50.0;
    if (hfov_degrees > 0.0) {
        from = FovSource::Parameter;
        cam.hfov_radians = hfov_degrees * k_pi / 180.0;
    } else {
        if (spec) {
            const float f = spec->get_float_attribute("Exif:FocalLengthIn35mmFilm", 0.0f);
            if (f > 0.0f) {
                focal_35mm = f;
                from = FovSource::Exif;
            }
        }
        cam.hfov_radians = 2.0 * std::atan(36.0 / (2.0 * focal_35mm)); // 36 mm film width
    }
    if (source)
        *source = from;
    cam.focal_pixels = 0.5 * width / std::tan(0.5 * cam.hfov_radians);

    // world_from_camera = R_pitch · R_roll (column-vector convention).
    const double p = pitch_degrees * k_pi / 180.0, r = roll_degrees * k_pi / 180.0;
    const Imath::M33d pitch(1, 0, 0, 0, std::cos(p), -std::sin(p), 0, std::sin(p), std::cos(p));
    const Imath::M33d roll(std::cos(r), -std::sin(r), 0, std::sin(r), std::cos(r), 0, 0, 0, 1);
    // Matrices here are column-vector matrices (m[row][col]) applied with
    // dfx::apply(); Imath's array product a*b is then the composition a·b.
    cam.world_from_camera = pitch * roll;
    cam.camera_from_world = cam.world_from_camera.transposed(); // inverse of a rotation
    return cam;
}

Camera
make_camera(const OIIO::ImageSpec& spec, double hfov_degrees, double pitch_degrees,
    double roll_degrees, FovSource* source)
{
    // A display window that is not set (0 × 0) is the data window.
    const bool has_display = spec.full_width > 0 && spec.full_height > 0;
    Camera cam = make_camera(has_display ? spec.full_width : spec.width,
        has_display ? spec.full_height : spec.height, hfov_degrees, &spec, pitch_degrees,
        roll_degrees, source);
    cam.width = spec.width;
    cam.height = spec.height;
    if (has_display) {
        cam.offset_x = double(spec.x) - double(spec.full_x);
        cam.offset_y = double(spec.y) - double(spec.full_y);
    }
    return cam;
}

void
set_camera_metadata(
    OIIO::ImageSpec& spec, double hfov_degrees, double pitch_degrees, double roll_degrees)
{
    spec.attribute("dfx:hfov", float(hfov_degrees));
    spec.attribute("dfx:pitch", float(pitch_degrees));
    spec.attribute("dfx:roll", float(roll_degrees));
}

bool
get_camera_metadata(
    const OIIO::ImageSpec& spec, double& hfov_degrees, double& pitch_degrees, double& roll_degrees)
{
    if (!spec.find_attribute("dfx:hfov"))
        return false;
    hfov_degrees = spec.get_float_attribute("dfx:hfov");
    pitch_degrees = spec.get_float_attribute("dfx:pitch");
    roll_degrees = spec.get_float_attribute("dfx:roll");
    return true;
}

void
lens_ray(const Camera& camera, const ThinLens& lens, double px, double py, double lx, double ly,
    Imath::V3d& origin, Imath::V3d& direction)
{
    const Imath::V3d d = camera.ray_direction(px, py);
    if (!lens.enabled()) {
        origin = Imath::V3d(0.0);
        direction = d;
        return;
    }
    const Imath::V3d axis = apply(camera.world_from_camera, Imath::V3d(0, 0, -1));
    const Imath::V3d focus_point = d * (lens.focus / d.dot(axis));
    origin
        = apply(camera.world_from_camera, Imath::V3d(lx * lens.aperture, ly * lens.aperture, 0.0));
    direction = (focus_point - origin).normalized();
}

double
coc_radius_pixels(const Camera& camera, const ThinLens& lens, double depth)
{
    if (!lens.enabled() || !(depth > 0))
        return 0.0;
    return camera.focal_pixels * lens.aperture * std::fabs(1.0 / lens.focus - 1.0 / depth);
}

} // namespace dfx
