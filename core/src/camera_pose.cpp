// SPDX-License-Identifier: Apache-2.0
// A camera placed in a scene's world: pose decomposition, dfx:world_from_camera
// metadata and Blender-convention camera files (dfx/camera.h).
#include <dfx/camera.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include <dfx/constants.h>
#include <dfx/image_io.h>
#include <dfx/metadata.h>

namespace dfx {

namespace {

constexpr double k_degrees = 180.0 / k_pi;

Imath::M33d
rotation_y(double a)
{
    // Turns +Z towards +X by a (column vectors, m[row][col]).
    return Imath::M33d(std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a));
}

Imath::M33d
rotation_part(const Imath::M44d& m)
{
    return Imath::M33d(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]);
}

Imath::M44d
rigid(const Imath::M33d& r, const Imath::V3d& t)
{
    return Imath::M44d(r[0][0], r[0][1], r[0][2], t.x, r[1][0], r[1][1], r[1][2], t.y, r[2][0],
        r[2][1], r[2][2], t.z, 0, 0, 0, 1);
}

} // namespace

Imath::M33d
CameraPose::scene_from_dfx_rotation() const
{
    return rotation_y(yaw_degrees / k_degrees);
}

Imath::M44d
CameraPose::scene_from_dfx() const
{
    return rigid(scene_from_dfx_rotation(), position);
}

Imath::M44d
CameraPose::dfx_from_scene() const
{
    const Imath::M33d r = scene_from_dfx_rotation().transposed();
    return rigid(r, -apply(r, position));
}

bool
decompose_camera_pose(const Imath::M44d& m, CameraPose& pose, std::string* why)
{
    auto fail = [&](const std::string& reason) {
        if (why)
            *why = reason;
        return false;
    };
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            if (!std::isfinite(m[r][c]))
                return fail("world_from_camera has a value that is not finite");
    if (std::fabs(m[3][0]) + std::fabs(m[3][1]) + std::fabs(m[3][2]) + std::fabs(m[3][3] - 1.0)
        > 1e-6)
        return fail("world_from_camera's last row must be 0 0 0 1 (a rigid transform)");
    const Imath::M33d R = rotation_part(m);
    const Imath::M33d RtR = R.transposed() * R;
    double off = 0;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            off = std::max(off, std::fabs(RtR[r][c] - (r == c ? 1.0 : 0.0)));
    if (off > 1e-4 || R.determinant() <= 0)
        return fail("world_from_camera's 3x3 part is not a rotation (scaled, sheared or "
                    "mirrored; apply the camera's scale in the DCC first)");
    // Forward f = R·(0,0,−1) = (−cos p · sin ψ, sin p, −cos p · cos ψ).
    const Imath::V3d f(-R[0][2], -R[1][2], -R[2][2]);
    const double pitch = std::asin(std::clamp(f.y, -1.0, 1.0));
    double yaw;
    if (std::hypot(f.x, f.z) > 1e-9) {
        yaw = std::atan2(-f.x, -f.z);
    } else {
        // Looking straight up or down: yaw and roll turn about the same axis;
        // take roll 0, so the camera's +X is R_y(ψ)·(1,0,0) = (cos ψ, 0, −sin ψ).
        yaw = std::atan2(-R[2][0], R[0][0]);
    }
    // R_roll = R_pitch^T · R_y(ψ)^T · R.
    const double cp = std::cos(pitch), sp = std::sin(pitch);
    const Imath::M33d pitch_m(1, 0, 0, 0, cp, -sp, 0, sp, cp);
    const Imath::M33d roll_m = pitch_m.transposed() * rotation_y(yaw).transposed() * R;
    pose.yaw_degrees = yaw * k_degrees;
    pose.pitch_degrees = pitch * k_degrees;
    pose.roll_degrees = std::atan2(roll_m[1][0], roll_m[0][0]) * k_degrees;
    pose.position = Imath::V3d(m[0][3], m[1][3], m[2][3]);
    return true;
}

Imath::M44d
world_from_camera(const CameraPose& pose)
{
    const double p = pose.pitch_degrees / k_degrees, r = pose.roll_degrees / k_degrees;
    const Imath::M33d pitch_m(1, 0, 0, 0, std::cos(p), -std::sin(p), 0, std::sin(p), std::cos(p));
    const Imath::M33d roll_m(std::cos(r), -std::sin(r), 0, std::sin(r), std::cos(r), 0, 0, 0, 1);
    return rigid(pose.scene_from_dfx_rotation() * pitch_m * roll_m, pose.position);
}

void
set_pose_metadata(OIIO::ImageSpec& spec, const Imath::M44d& m)
{
    std::vector<float> values(16);
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            values[size_t(4 * r + c)] = float(m[r][c]);
    set_float_array(spec, "dfx:world_from_camera", values);
}

bool
get_pose_metadata(const OIIO::ImageSpec& spec, CameraPose& pose, bool& present, std::string* why)
{
    pose = CameraPose();
    present = spec.find_attribute("dfx:world_from_camera") != nullptr;
    if (!present)
        return true;
    std::vector<float> v;
    if (!get_float_array(spec, "dfx:world_from_camera", v, 16)) {
        if (why)
            *why = "dfx:world_from_camera must hold 16 numbers (a row-major 4x4)";
        return false;
    }
    Imath::M44d m;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            m[r][c] = v[size_t(4 * r + c)];
    std::string reason;
    // Stored as float: a rotation keeps ~1e-7 of orthonormality.
    if (!decompose_camera_pose(m, pose, &reason)) {
        if (why)
            *why = "dfx:world_from_camera: " + reason;
        return false;
    }
    double hfov = 0, pitch = 0, roll = 0;
    if (get_camera_metadata(spec, hfov, pitch, roll)) {
        auto angle_diff
            = [](double a, double b) { return std::fabs(std::remainder(a - b, 360.0)); };
        if (angle_diff(pitch, pose.pitch_degrees) > 0.01
            || angle_diff(roll, pose.roll_degrees) > 0.01) {
            if (why)
                *why = "dfx:pitch " + std::to_string(pitch) + " / dfx:roll " + std::to_string(roll)
                    + " disagree with dfx:world_from_camera (pitch "
                    + std::to_string(pose.pitch_degrees) + ", roll "
                    + std::to_string(pose.roll_degrees) + ")";
            return false;
        }
    }
    return true;
}

bool
read_camera_file(
    const std::string& path, int width, int height, CameraFile& out, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = "camera file '" + path + "': " + why;
        return false;
    };
    std::string why;
    if (!check_input_file(path, &why)) {
        if (error)
            *error = why;
        return false;
    }
    nlohmann::json j;
    try {
        std::ifstream in(path);
        j = nlohmann::json::parse(in);
    } catch (const std::exception& e) {
        return fail(std::string("not valid JSON (") + e.what() + ")");
    }
    if (!j.is_object())
        return fail("the top level must be an object");
    auto number = [&](const char* key, double fallback, double& value) {
        if (!j.contains(key)) {
            value = fallback;
            return true;
        }
        if (!j[key].is_number() || !std::isfinite(j[key].get<double>()))
            return false;
        value = j[key].get<double>();
        return true;
    };
    // The pose.
    if (!j.contains("world_from_camera"))
        return fail("no \"world_from_camera\" (16 numbers, row-major 4x4)");
    std::vector<double> values;
    const nlohmann::json& w = j["world_from_camera"];
    if (w.is_array())
        for (const auto& row : w) {
            if (row.is_array())
                for (const auto& x : row)
                    values.push_back(x.is_number() ? x.get<double>() : NAN);
            else
                values.push_back(row.is_number() ? row.get<double>() : NAN);
        }
    if (values.size() != 16)
        return fail("\"world_from_camera\" must hold 16 numbers (row-major 4x4), found "
            + std::to_string(values.size()));
    Imath::M44d m;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            m[r][c] = values[size_t(4 * r + c)];
    const std::string up = j.value("up", std::string("z"));
    if (up == "z") {
        // Y-up world from Z-up world: (x, y, z) → (x, z, −y), applied on the left.
        Imath::M44d y_from_z(1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1);
        Imath::M44d p;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) {
                p[r][c] = 0;
                for (int k = 0; k < 4; ++k)
                    p[r][c] += y_from_z[r][k] * m[k][c];
            }
        m = p;
    } else if (up != "y") {
        return fail("\"up\" must be \"z\" or \"y\", not \"" + up + "\"");
    }
    CameraPose pose;
    if (!decompose_camera_pose(m, pose, &why))
        return fail(why);
    out.world_from_camera = m;

    // The lens.
    double shift_x = 0, shift_y = 0, pixel_aspect = 1;
    if (!number("shift_x", 0, shift_x) || !number("shift_y", 0, shift_y)
        || !number("pixel_aspect", 1, pixel_aspect))
        return fail("shift_x, shift_y and pixel_aspect must be numbers");
    if (shift_x != 0 || shift_y != 0)
        return fail("a shifted lens (shift_x/shift_y) is not supported: the principal point is the "
                    "image centre");
    if (std::fabs(pixel_aspect - 1) > 1e-6)
        return fail("non-square pixels (pixel_aspect) are not supported");
    if (j.contains("type") && j["type"] != "PERSP")
        return fail("only perspective cameras (\"type\": \"PERSP\") are supported");
    if (j.contains("resolution")) {
        const auto& res = j["resolution"];
        if (!res.is_array() || res.size() != 2 || !res[0].is_number() || !res[1].is_number()
            || !(res[0].get<double>() > 0) || !(res[1].get<double>() > 0))
            return fail("\"resolution\" must be [width, height]");
        const double aspect = res[0].get<double>() / res[1].get<double>();
        if (std::fabs(aspect / (double(width) / height) - 1) > 1e-3)
            return fail("its resolution " + std::to_string(res[0].get<int>()) + "x"
                + std::to_string(res[1].get<int>()) + " has another aspect than the image ("
                + std::to_string(width) + "x" + std::to_string(height) + ")");
    }
    double hfov = 0;
    if (!number("hfov_degrees", 0, hfov) || hfov < 0 || hfov >= 180)
        return fail("\"hfov_degrees\" must be a number in (0, 180)");
    if (hfov == 0) {
        double lens = 0, sensor_w = 36, sensor_h = 24;
        if (!number("lens_mm", 0, lens) || !(lens > 0))
            return fail("no \"lens_mm\" (focal length, mm) or \"hfov_degrees\"");
        if (!number("sensor_width_mm", 36, sensor_w) || !number("sensor_height_mm", 24, sensor_h)
            || !(sensor_w > 0) || !(sensor_h > 0))
            return fail("\"sensor_width_mm\" and \"sensor_height_mm\" must be positive numbers");
        const std::string fit = j.value("sensor_fit", std::string("AUTO"));
        // Blender: the sensor size spans the fitted image side.
        bool horizontal;
        double sensor = sensor_w;
        if (fit == "AUTO") {
            horizontal = width >= height;
        } else if (fit == "HORIZONTAL") {
            horizontal = true;
        } else if (fit == "VERTICAL") {
            horizontal = false;
            sensor = sensor_h;
        } else {
            return fail("\"sensor_fit\" must be AUTO, HORIZONTAL or VERTICAL, not \"" + fit + "\"");
        }
        const double half_tan = 0.5 * sensor / lens; // tan of half the fitted side's angle
        hfov = 2.0 * std::atan(horizontal ? half_tan : half_tan * double(width) / height)
            * k_degrees;
    }
    out.hfov_degrees = hfov;
    return true;
}

} // namespace dfx
