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

namespace {

/// An OBJ index (1-based, or negative = from the end) as 0-based, -1 if bad.
long
obj_index(const std::string& text, size_t count)
{
    if (text.empty())
        return -1;
    char* end = nullptr;
    const long i = std::strtol(text.c_str(), &end, 10);
    if (!end || *end || i == 0)
        return -1;
    const long k = i > 0 ? i - 1 : long(count) + i;
    return k >= 0 && size_t(k) < count ? k : -1;
}

/// One mesh of an OBJ file: its faces as (position, normal) corners with
/// file-wide indices, turned into a TriangleMesh with local indices in the
/// order of the file's vertices.
struct ObjObject {
    std::string name;
    std::vector<std::array<long, 2>> corners; // three per triangle
};

bool
finish_obj_object(const ObjObject& object, const std::vector<Imath::V3f>& positions,
    const std::vector<Imath::V3f>& normals, MeshList& meshes)
{
    if (object.corners.empty())
        return true;
    std::map<long, int> local; // file index -> mesh index, in file order
    for (const auto& c : object.corners)
        local.emplace(c[0], 0);
    TriangleMesh mesh;
    mesh.name = object.name;
    for (auto& [file_index, mesh_index] : local) {
        mesh_index = int(mesh.positions.size());
        mesh.positions.push_back(positions[size_t(file_index)]);
    }
    bool all_normals = true;
    std::vector<bool> has_normal(mesh.positions.size(), false);
    mesh.normals.assign(mesh.positions.size(), Imath::V3f(0));
    for (size_t k = 0; k < object.corners.size(); k += 3) {
        Imath::V3i t;
        for (int j = 0; j < 3; ++j) {
            const auto& c = object.corners[k + size_t(j)];
            t[j] = local[c[0]];
            if (c[1] >= 0) {
                mesh.normals[size_t(t[j])] = normals[size_t(c[1])];
                has_normal[size_t(t[j])] = true;
            } else {
                all_normals = false;
            }
        }
        mesh.triangles.push_back(t);
    }
    for (bool h : has_normal)
        all_normals = all_normals && h;
    if (!all_normals)
        mesh.normals.clear();
    meshes.push_back(std::move(mesh));
    return true;
}

bool
read_obj(std::istream& in, const std::string& path, MeshList& meshes, std::string* error)
{
    std::vector<Imath::V3f> positions, normals;
    ObjObject object;
    std::string line;
    int line_number = 0;
    auto fail = [&](const std::string& why) {
        if (error)
            *error = "cannot read '" + path + "' line " + std::to_string(line_number) + ": " + why;
        return false;
    };
    while (std::getline(in, line)) {
        ++line_number;
        std::istringstream words(line);
        std::string key;
        if (!(words >> key) || key[0] == '#')
            continue;
        if (key == "v" || key == "vn") {
            Imath::V3f p;
            if (!(words >> p.x >> p.y >> p.z))
                return fail("a vertex needs three numbers");
            (key == "v" ? positions : normals).push_back(p);
        } else if (key == "f") {
            std::vector<std::array<long, 2>> polygon;
            std::string corner;
            while (words >> corner) {
                const size_t slash = corner.find('/');
                const long v = obj_index(corner.substr(0, slash), positions.size());
                long n = -1;
                const size_t second
                    = slash == std::string::npos ? slash : corner.find('/', slash + 1);
                if (second != std::string::npos) {
                    n = obj_index(corner.substr(second + 1), normals.size());
                    if (n < 0)
                        return fail("bad normal index in '" + corner + "'");
                }
                if (v < 0)
                    return fail("bad vertex index in '" + corner + "'");
                polygon.push_back({ v, n });
            }
            if (polygon.size() < 3)
                return fail("a face needs three corners");
            for (size_t k = 1; k + 1 < polygon.size(); ++k) // fan
                object.corners.insert(
                    object.corners.end(), { polygon[0], polygon[k], polygon[k + 1] });
        } else if (key == "o" || key == "g") {
            finish_obj_object(object, positions, normals, meshes);
            object = ObjObject();
            std::getline(words >> std::ws, object.name);
        }
    }
    finish_obj_object(object, positions, normals, meshes);
    return true;
}

bool
read_ply(std::istream& in, const std::string& path, MeshList& meshes, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = "cannot read '" + path + "': " + why;
        return false;
    };
    std::string line, word;
    if (!std::getline(in, line) || OIIO::Strutil::strip(line) != "ply")
        return fail("not a PLY file");
    size_t nv = 0, nf = 0;
    std::vector<std::string> vertex_props;
    std::string element;
    while (std::getline(in, line)) {
        std::istringstream words(line);
        words >> word;
        if (word == "format") {
            words >> word;
            if (word != "ascii")
                return fail("only ASCII PLY is read (this one is " + word + ")");
        } else if (word == "element") {
            size_t count = 0;
            words >> element >> count;
            (element == "vertex" ? nv : element == "face" ? nf : count) = count;
        } else if (word == "property" && element == "vertex") {
            std::string type, name;
            words >> type >> name;
            vertex_props.push_back(name);
        } else if (word == "end_header") {
            break;
        }
    }
    auto column = [&](const char* name) {
        for (size_t k = 0; k < vertex_props.size(); ++k)
            if (vertex_props[k] == name)
                return int(k);
        return -1;
    };
    const int x = column("x"), y = column("y"), z = column("z");
    const int nx = column("nx"), ny = column("ny"), nz = column("nz");
    if (x < 0 || y < 0 || z < 0)
        return fail("the vertices have no x, y, z");
    const bool with_normals = nx >= 0 && ny >= 0 && nz >= 0;
    TriangleMesh mesh;
    std::vector<double> values(vertex_props.size());
    for (size_t i = 0; i < nv; ++i) {
        for (double& v : values)
            if (!(in >> v))
                return fail("vertex " + std::to_string(i) + " is incomplete");
        mesh.positions.emplace_back(
            float(values[size_t(x)]), float(values[size_t(y)]), float(values[size_t(z)]));
        if (with_normals)
            mesh.normals.emplace_back(
                float(values[size_t(nx)]), float(values[size_t(ny)]), float(values[size_t(nz)]));
    }
    for (size_t f = 0; f < nf; ++f) {
        size_t n = 0;
        if (!(in >> n) || n < 3)
            return fail("face " + std::to_string(f) + " is incomplete");
        std::vector<long> corners(n);
        for (long& c : corners)
            if (!(in >> c) || c < 0 || size_t(c) >= nv)
                return fail("face " + std::to_string(f) + " has a bad vertex index");
        for (size_t k = 1; k + 1 < n; ++k)
            mesh.triangles.emplace_back(int(corners[0]), int(corners[k]), int(corners[k + 1]));
    }
    meshes.push_back(std::move(mesh));
    return true;
}

} // namespace

bool
read_meshes(const std::string& path, MeshList& meshes, std::string* error)
{
    const std::string ext = OIIO::Strutil::lower(fs::path(path).extension().string());
    if (ext != ".obj" && ext != ".ply") {
        if (error)
            *error = "cannot read meshes from '" + path + "': use .obj or .ply";
        return false;
    }
    std::ifstream in(path);
    if (!in) {
        if (error)
            *error = "cannot read '" + path + "': cannot open the file";
        return false;
    }
    meshes.clear();
    return ext == ".obj" ? read_obj(in, path, meshes, error) : read_ply(in, path, meshes, error);
}

} // namespace dfx
