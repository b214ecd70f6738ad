// SPDX-License-Identifier: Apache-2.0
// Mesh files in (dfx/mesh.h read_meshes, Open Asset Import) and camera poses
// (dfx/camera.h). Oracles: the files are written here byte by byte (OBJ text,
// binary PLY, glTF with its buffer in base64) from shapes whose positions are
// known, node transforms and the Z-up turn in closed form; camera poses from
// Blender's Euler convention (R = Rz·Ry·Rx) worked by hand; Blender's
// sensor-fit rule for the field of view.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <dfx/camera.h>
#include <dfx/constants.h>
#include <dfx/mesh.h>

using namespace dfx;
using Imath::V3f;

namespace {

std::string
temp_file(const std::string& name)
{
    return (std::filesystem::temp_directory_path()
        / ("dfx_mesh_import_" + std::to_string(::getpid()) + "_" + name))
        .string();
}

void
write_text(const std::string& path, const std::string& text)
{
    std::ofstream(path, std::ios::binary) << text;
}

// An octahedron, outward counter-clockwise.
const std::vector<V3f> k_octa_positions
    = { { 1, 0, 0 }, { -1, 0, 0 }, { 0, 1, 0 }, { 0, -1, 0 }, { 0, 0, 1 }, { 0, 0, -1 } };
const std::vector<Imath::V3i> k_octa_triangles = { { 0, 2, 4 }, { 2, 1, 4 }, { 1, 3, 4 },
    { 3, 0, 4 }, { 2, 0, 5 }, { 1, 2, 5 }, { 3, 1, 5 }, { 0, 3, 5 } };

std::string
octa_obj(bool inverted = false, bool drop_face = false, bool inward_normals = false)
{
    std::string s = "o octa\n";
    for (const V3f& p : k_octa_positions)
        s += "v " + std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z)
            + "\n";
    for (const V3f& p : k_octa_positions) {
        const V3f n = inward_normals ? -p : p;
        s += "vn " + std::to_string(n.x) + " " + std::to_string(n.y) + " " + std::to_string(n.z)
            + "\n";
    }
    for (size_t k = drop_face ? 1 : 0; k < k_octa_triangles.size(); ++k) {
        Imath::V3i t = k_octa_triangles[k];
        if (inverted)
            std::swap(t[1], t[2]);
        s += "f";
        for (int j = 0; j < 3; ++j)
            s += " " + std::to_string(t[j] + 1) + "//" + std::to_string(t[j] + 1);
        s += "\n";
    }
    return s;
}

std::string
base64(const std::string& bytes)
{
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (size_t i = 0; i < bytes.size(); i += 3) {
        const unsigned b0 = uint8_t(bytes[i]),
                       b1 = i + 1 < bytes.size() ? uint8_t(bytes[i + 1]) : 0,
                       b2 = i + 2 < bytes.size() ? uint8_t(bytes[i + 2]) : 0;
        const unsigned v = (b0 << 16) | (b1 << 8) | b2;
        out += k[(v >> 18) & 63];
        out += k[(v >> 12) & 63];
        out += i + 1 < bytes.size() ? k[(v >> 6) & 63] : '=';
        out += i + 2 < bytes.size() ? k[v & 63] : '=';
    }
    return out;
}

/// Meshes are compared by their triangles' corner positions (a reader may
/// number the vertices in another order).
void
expect_same_triangles(const TriangleMesh& mesh, const std::vector<V3f>& positions,
    const std::vector<Imath::V3i>& triangles, float tolerance)
{
    ASSERT_EQ(mesh.triangles.size(), triangles.size());
    for (size_t k = 0; k < triangles.size(); ++k)
        for (int j = 0; j < 3; ++j) {
            const V3f a = mesh.positions[size_t(mesh.triangles[k][j])];
            const V3f b = positions[size_t(triangles[k][j])];
            EXPECT_LE((a - b).length(), tolerance) << "triangle " << k << " corner " << j;
        }
}

std::string
read_error(const std::string& path)
{
    MeshList meshes;
    std::string why;
    EXPECT_FALSE(read_meshes(path, meshes, &why)) << path;
    return why;
}

} // namespace

TEST(MeshImport, ObjReadsWeldsAndTurnsZUp)
{
    const std::string path = temp_file("octa.obj");
    write_text(path, octa_obj());
    MeshList meshes;
    std::string why;
    ASSERT_TRUE(read_meshes(path, meshes, &why)) << why;
    ASSERT_EQ(meshes.size(), 1u);
    EXPECT_EQ(meshes[0].name, "octa");
    EXPECT_EQ(meshes[0].positions.size(), 6u); // welded back from one vertex per corner
    EXPECT_EQ(meshes[0].normals.size(), 6u);
    expect_same_triangles(meshes[0], k_octa_positions, k_octa_triangles, 0);
    EXPECT_TRUE(check_mesh(meshes[0], &why)) << why;
    // Z-up: (x, y, z) → (x, z, −y).
    ASSERT_TRUE(read_meshes(path, meshes, &why, MeshFrame::ZUp)) << why;
    std::vector<V3f> turned;
    for (const V3f& p : k_octa_positions)
        turned.emplace_back(p.x, p.z, -p.y);
    expect_same_triangles(meshes[0], turned, k_octa_triangles, 0);
    for (size_t i = 0; i < meshes[0].positions.size(); ++i) // normals turn with them
        EXPECT_LE((meshes[0].normals[i] - meshes[0].positions[i]).length(), 1e-6f);
    std::filesystem::remove(path);
}

TEST(MeshImport, BinaryPlyKeepsEveryFloatBit)
{
    // Binary PLY stores float32: the positions come back bit for bit.
    const std::vector<V3f> positions = [] {
        std::vector<V3f> p;
        for (const V3f& q : k_octa_positions)
            p.push_back(V3f(0.0123456789f, -0.3f, -0.71f) + 0.0471f * q);
        return p;
    }();
    std::string bytes = "ply\nformat binary_little_endian 1.0\nelement vertex 6\n"
                        "property float x\nproperty float y\nproperty float z\n"
                        "element face 8\nproperty list uchar int vertex_indices\nend_header\n";
    for (const V3f& p : positions)
        bytes.append(reinterpret_cast<const char*>(&p), sizeof(p));
    for (const Imath::V3i& t : k_octa_triangles) {
        bytes += char(3);
        bytes.append(reinterpret_cast<const char*>(&t), sizeof(t));
    }
    const std::string path = temp_file("octa.ply");
    write_text(path, bytes);
    MeshList meshes;
    std::string why;
    ASSERT_TRUE(read_meshes(path, meshes, &why)) << why;
    ASSERT_EQ(meshes.size(), 1u);
    expect_same_triangles(meshes[0], positions, k_octa_triangles, 0);
    std::filesystem::remove(path);
}

TEST(MeshImport, GltfNodeTransformsAreApplied)
{
    // Two nodes share one octahedron: one translated, turned 90° about +Y and
    // scaled by 2; one mirrored in x (its winding must be reversed to stay
    // outward).
    std::string buffer;
    for (const V3f& p : k_octa_positions)
        buffer.append(reinterpret_cast<const char*>(&p), sizeof(p));
    for (const Imath::V3i& t : k_octa_triangles)
        for (int j = 0; j < 3; ++j) {
            const uint16_t i = uint16_t(t[j]);
            buffer.append(reinterpret_cast<const char*>(&i), 2);
        }
    char h_text[32];
    std::snprintf(h_text, sizeof(h_text), "%.17g", std::sqrt(0.5)); // a unit quaternion
    const std::string h = h_text;
    const std::string json = R"({"asset": {"version": "2.0"}, "scene": 0,
  "scenes": [{"nodes": [0, 1]}],
  "nodes": [{"name": "turned", "mesh": 0, "translation": [1, 2, 3],
             "rotation": [0, )"
        + h + ", 0, " + h + R"(], "scale": [2, 2, 2]},
            {"name": "mirrored", "mesh": 0, "scale": [-1, 1, 1]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
  "buffers": [{"byteLength": )"
        + std::to_string(buffer.size()) + R"(, "uri": "data:application/octet-stream;base64,)"
        + base64(buffer) + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 72},
                  {"buffer": 0, "byteOffset": 72, "byteLength": 48}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3",
                 "min": [-1, -1, -1], "max": [1, 1, 1]},
                {"bufferView": 1, "componentType": 5123, "count": 24, "type": "SCALAR"}]})";
    const std::string path = temp_file("octa.gltf");
    write_text(path, json);
    MeshList meshes;
    std::string why;
    ASSERT_TRUE(read_meshes(path, meshes, &why)) << why;
    ASSERT_EQ(meshes.size(), 2u);
    EXPECT_EQ(meshes[0].name, "turned");
    EXPECT_EQ(meshes[1].name, "mirrored");
    // R_y(90°): (x, y, z) → (z, y, −x); then ×2, then + (1, 2, 3).
    std::vector<V3f> turned, mirrored;
    for (const V3f& p : k_octa_positions) {
        turned.push_back(V3f(1, 2, 3) + 2.0f * V3f(p.z, p.y, -p.x));
        mirrored.push_back(V3f(-p.x, p.y, p.z));
    }
    expect_same_triangles(meshes[0], turned, k_octa_triangles, 1e-6f);
    ASSERT_EQ(meshes[1].triangles.size(), k_octa_triangles.size());
    EXPECT_GT(signed_volume(meshes[1]), 0); // still outward
    EXPECT_NEAR(signed_volume(meshes[0]), 8 * 4.0 / 3.0, 1e-5); // octahedron volume 4/3, ×2³
    std::filesystem::remove(path);
}

TEST(MeshImport, BadMeshesAreRefusedNamingTheFileAndTheMesh)
{
    struct Case {
        const char* name;
        std::string text;
        const char* says;
    };
    const Case cases[] = {
        { "open.obj", octa_obj(false, true), "not a closed, consistently oriented surface" },
        { "inverted.obj", octa_obj(true), "the faces point inwards" },
        { "inward_normals.obj", octa_obj(false, false, true), "vertex normal(s) point inwards" },
        { "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "" },
        { "not_a_mesh.glb", "garbage", "" },
        { "truncated.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "" },
    };
    for (const Case& c : cases) {
        const std::string path = temp_file(c.name);
        write_text(path, c.text);
        const std::string why = read_error(path);
        EXPECT_NE(why.find("cannot read '" + path + "'"), std::string::npos) << why;
        EXPECT_NE(why.find(c.says), std::string::npos) << c.name << ": " << why;
        if (std::strstr(c.name, ".obj") && *c.says) {
            EXPECT_NE(why.find("mesh 'octa'"), std::string::npos) << why;
        }
        std::filesystem::remove(path);
    }
    EXPECT_NE(read_error("x.stl").find("not a mesh file"), std::string::npos);
}

TEST(MeshImport, CheckMeshFindsNonFiniteAndDegenerate)
{
    TriangleMesh octa;
    octa.positions = k_octa_positions;
    octa.triangles = k_octa_triangles;
    std::string why;
    EXPECT_TRUE(check_mesh(octa, &why)) << why;
    TriangleMesh nan = octa;
    nan.positions[3].y = std::nanf("");
    EXPECT_FALSE(check_mesh(nan, &why));
    EXPECT_NE(why.find("vertex 3 is not finite"), std::string::npos) << why;
    // A closed "tetrahedron" whose fourth vertex is the midpoint of an edge.
    TriangleMesh flat;
    flat.positions = { { 0, 0, 0 }, { 1, 0, 0 }, { 0, 1, 0 }, { 0.5f, 0, 0 } };
    flat.triangles = { { 0, 2, 1 }, { 0, 1, 3 }, { 0, 3, 2 }, { 1, 2, 3 } };
    EXPECT_FALSE(check_mesh(flat, &why));
    EXPECT_NE(why.find("degenerate"), std::string::npos) << why;
    TriangleMesh empty;
    EXPECT_FALSE(check_mesh(empty, &why));
}

TEST(CameraPose, DecomposeInvertsCompose)
{
    for (int i = 0; i < 50; ++i) {
        CameraPose pose;
        pose.yaw_degrees = -180 + 7.3 * i;
        pose.pitch_degrees = -85 + 3.4 * i;
        pose.roll_degrees = 170 - 6.9 * i;
        pose.position = Imath::V3d(0.3 * i, -2.0 + 0.1 * i, 5.0 - 0.2 * i);
        CameraPose back;
        std::string why;
        ASSERT_TRUE(decompose_camera_pose(world_from_camera(pose), back, &why)) << why;
        EXPECT_NEAR(std::remainder(back.yaw_degrees - pose.yaw_degrees, 360.0), 0, 1e-9);
        EXPECT_NEAR(back.pitch_degrees, pose.pitch_degrees, 1e-9);
        EXPECT_NEAR(std::remainder(back.roll_degrees - pose.roll_degrees, 360.0), 0, 1e-9);
        EXPECT_NEAR((back.position - pose.position).length(), 0, 1e-12);
        // scene_from_dfx · dfx_from_scene = identity; the camera is at the origin of dfx.
        const Imath::M44d a = pose.scene_from_dfx(), b = pose.dfx_from_scene();
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) {
                double s = 0;
                for (int k = 0; k < 4; ++k)
                    s += a[r][k] * b[k][c];
                EXPECT_NEAR(s, r == c ? 1.0 : 0.0, 1e-12);
            }
    }
    CameraPose pose;
    Imath::M44d scaled;
    scaled[0][0] = 2;
    std::string why;
    EXPECT_FALSE(decompose_camera_pose(scaled, pose, &why));
    EXPECT_NE(why.find("not a rotation"), std::string::npos) << why;
}

namespace {

/// A Blender camera: Euler XYZ (degrees) → matrix_world = T · Rz · Ry · Rx.
std::string
blender_camera_json(
    double ax, double ay, double az, const Imath::V3d& location, const std::string& extra = "")
{
    const double x = ax * k_pi / 180, y = ay * k_pi / 180, z = az * k_pi / 180;
    const Imath::M33d rx(1, 0, 0, 0, std::cos(x), -std::sin(x), 0, std::sin(x), std::cos(x));
    const Imath::M33d ry(std::cos(y), 0, std::sin(y), 0, 1, 0, -std::sin(y), 0, std::cos(y));
    const Imath::M33d rz(std::cos(z), -std::sin(z), 0, std::sin(z), std::cos(z), 0, 0, 0, 1);
    const Imath::M33d r = rz * ry * rx;
    std::string m;
    for (int i = 0; i < 3; ++i)
        m += "[" + std::to_string(r[i][0]) + ", " + std::to_string(r[i][1]) + ", "
            + std::to_string(r[i][2]) + ", " + std::to_string(location[i]) + "], ";
    return R"({"up": "z", "world_from_camera": [)" + m + R"([0, 0, 0, 1]], "lens_mm": 32,
        "sensor_width_mm": 36, "sensor_height_mm": 24)"
        + extra + "}";
}

} // namespace

TEST(CameraPose, BlenderCameraFileGivesPitchRollYawAndHfov)
{
    // Blender: rotation X = 90° looks along the world's +Y, horizontal; a
    // further X rotation p pitches it up by p; Z = γ turns the heading
    // counter-clockwise seen from above, which in DropletFX's Y-up world is
    // yaw γ; with X = 90°, Y = β tilts the camera's right side down, roll −β.
    const std::string path = temp_file("camera.json");
    struct Case {
        double ax, ay, az, pitch, roll, yaw;
    };
    for (const Case c : { Case { 90, 0, 0, 0, 0, 0 }, Case { 100, 0, 30, 10, 0, 30 },
             Case { 75, 0, -120, -15, 0, -120 }, Case { 90, 12, 0, 0, -12, 0 } }) {
        write_text(path, blender_camera_json(c.ax, c.ay, c.az, Imath::V3d(1, -4, 2)));
        CameraFile file;
        std::string why;
        ASSERT_TRUE(read_camera_file(path, 160, 120, file, &why)) << why;
        CameraPose pose;
        ASSERT_TRUE(decompose_camera_pose(file.world_from_camera, pose, &why)) << why;
        EXPECT_NEAR(pose.pitch_degrees, c.pitch, 1e-4);
        EXPECT_NEAR(pose.roll_degrees, c.roll, 1e-4);
        EXPECT_NEAR(pose.yaw_degrees, c.yaw, 1e-4);
        // Blender (1, −4, 2) is Y-up (1, 2, 4).
        EXPECT_NEAR((pose.position - Imath::V3d(1, 2, 4)).length(), 0, 1e-9);
        // Sensor fit AUTO, landscape: the 36 mm width spans the image width.
        EXPECT_NEAR(file.hfov_degrees, 2 * std::atan(18.0 / 32) * 180 / k_pi, 1e-9);
    }
    // Portrait AUTO: the 36 mm spans the height; VERTICAL: sensor height spans it.
    write_text(path, blender_camera_json(90, 0, 0, Imath::V3d(0, 0, 0)));
    CameraFile file;
    std::string why;
    ASSERT_TRUE(read_camera_file(path, 120, 160, file, &why)) << why;
    EXPECT_NEAR(file.hfov_degrees, 2 * std::atan(18.0 / 32 * 120 / 160) * 180 / k_pi, 1e-9);
    write_text(
        path, blender_camera_json(90, 0, 0, Imath::V3d(0, 0, 0), R"(, "sensor_fit": "VERTICAL")"));
    ASSERT_TRUE(read_camera_file(path, 160, 120, file, &why)) << why;
    EXPECT_NEAR(file.hfov_degrees, 2 * std::atan(12.0 / 32 * 160 / 120) * 180 / k_pi, 1e-9);
    // What cannot be represented is refused, naming the file.
    for (const std::string& extra : { std::string(R"(, "shift_x": 0.1)"),
             std::string(R"(, "type": "ORTHO")"), std::string(R"(, "resolution": [100, 100])"),
             std::string(R"(, "sensor_fit": "DIAGONAL")"), std::string(R"(, "up": "x")") }) {
        write_text(path, blender_camera_json(90, 0, 0, Imath::V3d(0, 0, 0), extra));
        EXPECT_FALSE(read_camera_file(path, 160, 120, file, &why)) << extra;
        EXPECT_NE(why.find("camera file '" + path + "'"), std::string::npos) << why;
    }
    write_text(path, "{ not json");
    EXPECT_FALSE(read_camera_file(path, 160, 120, file, &why));
    EXPECT_NE(why.find("not valid JSON"), std::string::npos) << why;
    std::filesystem::remove(path);
}
