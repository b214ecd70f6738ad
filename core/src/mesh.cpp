// SPDX-License-Identifier: Apache-2.0
#include <dfx/mesh.h>

#include <dfx/output_commit.h>

#include <unistd.h>

#include <array>
#include <cstdio>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <OpenImageIO/strutil.h>

namespace fs = std::filesystem;

namespace dfx {

bool
is_watertight(const TriangleMesh& mesh, std::string* why)
{
    // Each directed edge must appear exactly once and its reverse exactly once.
    std::map<std::pair<int, int>, int> directed;
    const int nv = int(mesh.positions.size());
    for (const Imath::V3i& t : mesh.triangles) {
        for (int k = 0; k < 3; ++k) {
            const int a = t[k], b = t[(k + 1) % 3];
            if (a < 0 || a >= nv || b < 0 || b >= nv || a == b) {
                if (why)
                    *why = "triangle with an invalid or repeated vertex index";
                return false;
            }
            if (++directed[{ a, b }] > 1) {
                if (why)
                    *why = "edge " + std::to_string(a) + "-" + std::to_string(b)
                        + " used twice in the same direction (inconsistent orientation "
                          "or non-manifold)";
                return false;
            }
        }
    }
    for (const auto& [edge, count] : directed) {
        if (!directed.count({ edge.second, edge.first })) {
            if (why)
                *why = "boundary edge " + std::to_string(edge.first) + "-"
                    + std::to_string(edge.second) + " (surface not closed)";
            return false;
        }
    }
    return !mesh.triangles.empty();
}

double
signed_volume(const TriangleMesh& mesh)
{
    // V = (1/6) Σ p0 · (p1 × p2)
    double volume = 0.0;
    for (const Imath::V3i& t : mesh.triangles) {
        const Imath::V3d p0(mesh.positions[t[0]]), p1(mesh.positions[t[1]]),
            p2(mesh.positions[t[2]]);
        volume += p0.dot(p1.cross(p2));
    }
    return volume / 6.0;
}

std::vector<Imath::V3d>
area_weighted_normal_sums(const TriangleMesh& mesh, size_t first, size_t last)
{
    std::vector<Imath::V3d> sum(mesh.positions.size(), Imath::V3d(0));
    for (size_t f = first; f < last && f < mesh.triangles.size(); ++f) {
        const Imath::V3i& t = mesh.triangles[f];
        const Imath::V3d p0(mesh.positions[t[0]]), p1(mesh.positions[t[1]]),
            p2(mesh.positions[t[2]]);
        const Imath::V3d area_normal = (p1 - p0).cross(p2 - p0); // 2·area·n
        for (int k = 0; k < 3; ++k)
            sum[t[k]] += area_normal;
    }
    return sum;
}

void
compute_vertex_normals(TriangleMesh& mesh)
{
    const std::vector<Imath::V3d> sum = area_weighted_normal_sums(mesh, 0, mesh.triangles.size());
    mesh.normals.resize(mesh.positions.size());
    for (size_t i = 0; i < sum.size(); ++i) {
        const double len = sum[i].length();
        mesh.normals[i] = len > 0 ? Imath::V3f(sum[i] / len) : Imath::V3f(0, 0, 1);
    }
}

namespace {

bool
write_obj(FILE* f, const MeshList& meshes)
{
    std::fprintf(f, "# DropletFX droplet meshes (world frame, metres, +Y up)\n");
    size_t base = 1;
    for (size_t m = 0; m < meshes.size(); ++m) {
        const TriangleMesh& mesh = meshes[m];
        const bool has_normals = mesh.normals.size() == mesh.positions.size();
        std::fprintf(f, "o %s\n",
            mesh.name.empty() ? ("droplet_" + std::to_string(m)).c_str() : mesh.name.c_str());
        for (const auto& p : mesh.positions)
            std::fprintf(f, "v %.9g %.9g %.9g\n", p.x, p.y, p.z);
        if (has_normals)
            for (const auto& n : mesh.normals)
                std::fprintf(f, "vn %.7g %.7g %.7g\n", n.x, n.y, n.z);
        for (const auto& t : mesh.triangles) {
            if (has_normals)
                std::fprintf(f, "f %zu//%zu %zu//%zu %zu//%zu\n", t[0] + base, t[0] + base,
                    t[1] + base, t[1] + base, t[2] + base, t[2] + base);
            else
                std::fprintf(f, "f %zu %zu %zu\n", t[0] + base, t[1] + base, t[2] + base);
        }
        base += mesh.positions.size();
    }
    return true;
}

bool
write_ply(FILE* f, const MeshList& meshes)
{
    size_t nv = 0, nf = 0;
    bool all_normals = true;
    for (const auto& mesh : meshes) {
        nv += mesh.positions.size();
        nf += mesh.triangles.size();
        all_normals &= mesh.normals.size() == mesh.positions.size();
    }
    std::fprintf(f, "ply\nformat ascii 1.0\ncomment DropletFX droplet meshes (metres, +Y up)\n");
    std::fprintf(
        f, "element vertex %zu\nproperty float x\nproperty float y\nproperty float z\n", nv);
    if (all_normals)
        std::fprintf(f, "property float nx\nproperty float ny\nproperty float nz\n");
    std::fprintf(f, "element face %zu\nproperty list uchar int vertex_indices\nend_header\n", nf);
    for (const auto& mesh : meshes)
        for (size_t i = 0; i < mesh.positions.size(); ++i) {
            const auto& p = mesh.positions[i];
            if (all_normals)
                std::fprintf(f, "%.9g %.9g %.9g %.7g %.7g %.7g\n", p.x, p.y, p.z, mesh.normals[i].x,
                    mesh.normals[i].y, mesh.normals[i].z);
            else
                std::fprintf(f, "%.9g %.9g %.9g\n", p.x, p.y, p.z);
        }
    size_t base = 0;
    for (const auto& mesh : meshes) {
        for (const auto& t : mesh.triangles)
            std::fprintf(f, "3 %zu %zu %zu\n", t[0] + base, t[1] + base, t[2] + base);
        base += mesh.positions.size();
    }
    return true;
}

} // namespace

bool
write_meshes_file(
    const MeshList& meshes, const std::string& file, const std::string& target, std::string* error)
{
    const std::string ext = OIIO::Strutil::lower(fs::path(target).extension().string());
    if (ext != ".obj" && ext != ".ply") {
        if (error)
            *error = "cannot write meshes to '" + target + "': use .obj or .ply";
        return false;
    }
    FILE* f = std::fopen(file.c_str(), "w");
    if (!f) {
        if (error)
            *error = "cannot write '" + target + "': " + std::strerror(errno);
        return false;
    }
    bool ok = ext == ".obj" ? write_obj(f, meshes) : write_ply(f, meshes);
    ok = !std::ferror(f) && ok;
    ok = (std::fclose(f) == 0) && ok;
    if (!ok && error)
        *error = "cannot write '" + target + "': the disk is full or the file is unwritable";
    return ok;
}

bool
write_meshes(const MeshList& meshes, const std::string& path, std::string* error)
{
    const std::string tmp = temporary_path_for(path);
    install_temporary_cleanup();
    register_temporary(tmp);
    bool ok = write_meshes_file(meshes, tmp, path, error);
    std::error_code ec;
    if (ok) {
        fs::rename(tmp, path, ec);
        if (ec && error)
            *error = "cannot write '" + path + "': " + ec.message();
        ok = !ec;
    }
    if (!ok)
        fs::remove(tmp, ec);
    unregister_temporary(tmp);
    return ok;
}

} // namespace dfx
