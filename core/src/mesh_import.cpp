// SPDX-License-Identifier: Apache-2.0
// Mesh files in: Open Asset Import (libassimp 5.2, Debian's libassimp-dev)
// reads the formats, this file turns its scene graph into droplet meshes and
// checks them (dfx/mesh.h read_meshes, check_mesh).
#include <dfx/mesh.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <OpenImageIO/strutil.h>

#include <dfx/budget.h>

namespace fs = std::filesystem;

namespace dfx {

bool
parse_mesh_frame(const std::string& text, MeshFrame& frame)
{
    const std::string t = OIIO::Strutil::lower(text);
    if (t == "yup")
        frame = MeshFrame::YUp;
    else if (t == "zup")
        frame = MeshFrame::ZUp;
    else
        return false;
    return true;
}

bool
is_mesh_import_file(const std::string& path)
{
    const std::string ext = OIIO::Strutil::lower(fs::path(path).extension().string());
    return ext == ".obj" || ext == ".ply" || ext == ".gltf" || ext == ".glb";
}

bool
check_mesh(const TriangleMesh& mesh, std::string* why)
{
    auto fail = [&](const std::string& reason) {
        if (why)
            *why = reason;
        return false;
    };
    if (mesh.triangles.empty())
        return fail("no triangles");
    Imath::V3d lo(HUGE_VAL), hi(-HUGE_VAL);
    for (size_t i = 0; i < mesh.positions.size(); ++i) {
        const Imath::V3f& p = mesh.positions[i];
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
            return fail("vertex " + std::to_string(i) + " is not finite");
        for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], double(p[k]));
            hi[k] = std::max(hi[k], double(p[k]));
        }
    }
    for (size_t i = 0; i < mesh.normals.size(); ++i) {
        const Imath::V3f& n = mesh.normals[i];
        if (!std::isfinite(n.x) || !std::isfinite(n.y) || !std::isfinite(n.z) || n.length() < 1e-6f)
            return fail("the normal of vertex " + std::to_string(i) + " is zero or not finite");
    }
    const int nv = int(mesh.positions.size());
    const double diagonal2 = (hi - lo).length2();
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
        const Imath::V3i& t = mesh.triangles[f];
        if (std::min({ t[0], t[1], t[2] }) < 0 || std::max({ t[0], t[1], t[2] }) >= nv)
            return fail("triangle " + std::to_string(f) + " refers to a missing vertex");
        const Imath::V3d p0(mesh.positions[size_t(t[0])]), p1(mesh.positions[size_t(t[1])]),
            p2(mesh.positions[size_t(t[2])]);
        // Twice the area against the bounding box: a collinear float triangle
        // leaves ~1e-7·L² of rounding, a real one of a million-face droplet
        // ~1e-6·L².
        if ((p1 - p0).cross(p2 - p0).length() <= 1e-12 * diagonal2)
            return fail("triangle " + std::to_string(f) + " is degenerate (zero area)");
    }
    std::string open;
    if (!is_watertight(mesh, &open))
        return fail("not a closed, consistently oriented surface: " + open);
    const double volume = signed_volume(mesh);
    if (!(volume > 0))
        return fail("the faces point inwards (signed volume " + std::to_string(volume)
            + " m³ < 0): flip the normals (Blender: Mesh > Normals > Flip)");
    if (!mesh.normals.empty()) {
        // A vertex normal is inward when it points against every face that
        // uses the vertex (a crease vertex may keep one side's normal).
        std::vector<char> outward(mesh.positions.size(), 0);
        for (const Imath::V3i& t : mesh.triangles) {
            const Imath::V3d p0(mesh.positions[size_t(t[0])]), p1(mesh.positions[size_t(t[1])]),
                p2(mesh.positions[size_t(t[2])]);
            const Imath::V3d face = (p1 - p0).cross(p2 - p0);
            for (int k = 0; k < 3; ++k)
                if (face.dot(Imath::V3d(mesh.normals[size_t(t[k])])) > 0.0)
                    outward[size_t(t[k])] = 1;
        }
        size_t inward = 0, first = 0;
        for (size_t i = 0; i < outward.size() && i < mesh.normals.size(); ++i)
            if (!outward[i] && inward++ == 0)
                first = i;
        if (inward)
            return fail(std::to_string(inward)
                + " vertex normal(s) point inwards, against every "
                  "face of their vertex (first: vertex "
                + std::to_string(first) + ")");
    }
    return true;
}

void
transform_meshes(MeshList& meshes, const Imath::M44d& m)
{
    for (TriangleMesh& mesh : meshes) {
        for (Imath::V3f& p : mesh.positions) {
            const Imath::V3d q(p);
            p = Imath::V3f(float(m[0][0] * q.x + m[0][1] * q.y + m[0][2] * q.z + m[0][3]),
                float(m[1][0] * q.x + m[1][1] * q.y + m[1][2] * q.z + m[1][3]),
                float(m[2][0] * q.x + m[2][1] * q.y + m[2][2] * q.z + m[2][3]));
        }
        for (Imath::V3f& n : mesh.normals) {
            const Imath::V3d q(n);
            n = Imath::V3f(Imath::V3d(m[0][0] * q.x + m[0][1] * q.y + m[0][2] * q.z,
                m[1][0] * q.x + m[1][1] * q.y + m[1][2] * q.z,
                m[2][0] * q.x + m[2][1] * q.y + m[2][2] * q.z)
                               .normalized());
        }
    }
}

namespace {

/// The corners of one node's meshes in world coordinates, welded by position.
struct Welder {
    TriangleMesh mesh;
    std::map<std::array<float, 3>, int> index; // position -> vertex
    std::vector<Imath::V3f> first_normal;
    bool normals = true; // every corner has a normal and welded corners agree

    int add(const Imath::V3f& p, const Imath::V3f* n)
    {
        const auto [it, inserted] = index.emplace(std::array<float, 3> { p.x, p.y, p.z }, 0);
        if (inserted) {
            it->second = int(mesh.positions.size());
            mesh.positions.push_back(p);
            first_normal.push_back(n ? *n : Imath::V3f(0));
        } else if (n && (*n - first_normal[size_t(it->second)]).length() > 1e-5f) {
            normals = false;
        }
        if (!n)
            normals = false;
        return it->second;
    }
};

Imath::V3f
frame_point(const aiMatrix4x4& m, const aiVector3D& v, MeshFrame frame, bool direction)
{
    // assimp matrices are row-major with column vectors (translation a4 b4 c4).
    const double w = direction ? 0.0 : 1.0;
    const double x = double(m.a1) * v.x + double(m.a2) * v.y + double(m.a3) * v.z + m.a4 * w;
    const double y = double(m.b1) * v.x + double(m.b2) * v.y + double(m.b3) * v.z + m.b4 * w;
    const double z = double(m.c1) * v.x + double(m.c2) * v.y + double(m.c3) * v.z + m.c4 * w;
    // Z-up files: (x, y, z) → (x, z, −y).
    return frame == MeshFrame::ZUp ? Imath::V3f(float(x), float(z), float(-y))
                                   : Imath::V3f(float(x), float(y), float(z));
}

struct NodeGeometry {
    std::string name;
    aiMatrix4x4 world_from_node;
    const aiNode* node;
};

void
collect_nodes(const aiNode* node, const aiMatrix4x4& parent, std::vector<NodeGeometry>& out)
{
    const aiMatrix4x4 world = parent * node->mTransformation;
    if (node->mNumMeshes > 0)
        out.push_back({ node->mName.C_Str(), world, node });
    for (unsigned c = 0; c < node->mNumChildren; ++c)
        collect_nodes(node->mChildren[c], world, out);
}

// Bytes an element's record takes at least in a PLY body: binary, the sum of
// its scalar sizes (a list: its count's size); ASCII, two characters per
// property ("0 ").
size_t
ply_type_size(const std::string& type)
{
    static const std::map<std::string, size_t> sizes = { { "char", 1 }, { "uchar", 1 },
        { "int8", 1 }, { "uint8", 1 }, { "short", 2 }, { "ushort", 2 }, { "int16", 2 },
        { "uint16", 2 }, { "int", 4 }, { "uint", 4 }, { "int32", 4 }, { "uint32", 4 },
        { "float", 4 }, { "float32", 4 }, { "double", 8 }, { "float64", 8 } };
    const auto it = sizes.find(type);
    return it == sizes.end() ? 1 : it->second;
}

// What a mesh file's size or header lets us know before the importer
// allocates (docs/design.md §14): a PLY header's element counts against the
// body the file has room for and against the memory budget; any other format
// by its size (the importer holds several times the file). Empty when fine.
std::string
mesh_file_problem(const std::string& path)
{
    std::error_code ec;
    const double file_size = double(fs::file_size(path, ec));
    if (ec)
        return {};
    // Scene, vertices, faces and the post-processing copies: about 16 bytes
    // of memory per byte of an OBJ or glTF; binary PLY and GLB pack tighter,
    // so their header or buffer sizes decide below.
    std::string why;
    if (!check_memory(16.0 * file_size, "'" + path + "' (" + format_bytes(file_size) + ")", &why))
        return why;
    // The contents must be what the extension says: Open Asset Import tries
    // every importer it has on a file its extension's importer declines, so a
    // PLY header named .gltf met the PLY importer's endless header read (the
    // mesh fuzzer's fourth find) past every check below.
    const std::string ext = OIIO::Strutil::lower(fs::path(path).extension().string());
    std::string start(4, '\0');
    {
        std::ifstream head(path, std::ios::binary);
        head.read(&start[0], 4);
        start.resize(size_t(std::max<std::streamsize>(0, head.gcount())));
    }
    const bool looks_ply = start.size() >= 3 && OIIO::Strutil::iequals(start.substr(0, 3), "ply");
    const bool looks_glb = start == "glTF";
    if (looks_ply && ext != ".ply")
        return "its contents are a PLY file, not " + ext + " data";
    if (looks_glb && ext != ".glb")
        return "its contents are a binary glTF (.glb) file, not " + ext + " data";
    if (ext == ".glb" && !looks_glb)
        return "a .glb file must start with 'glTF' (not a binary glTF file, or corrupt)";
    if (ext == ".gltf") {
        std::ifstream text(path, std::ios::binary);
        char c = 0;
        while (text.get(c) && (c == ' ' || c == '\t' || c == '\r' || c == '\n'))
            ;
        if (c != '{')
            return "a .gltf file must be a JSON object, starting with '{' (not a glTF file, or "
                   "corrupt)";
    }
    if (ext != ".ply")
        return {};
    std::ifstream in(path, std::ios::binary);
    std::string line;
    // Open Asset Import also takes a first line that only starts with "ply"
    // (the mesh fuzzer's "ply\xcc") and then reads such a header for ever.
    if (!std::getline(in, line) || OIIO::Strutil::strip(line) != "ply")
        return "the first line of a PLY file must be 'ply' (not a PLY file, or corrupt)";
    bool binary = false;
    double records = 0, body_bytes = 0; // the least the declared elements need
    double element_count = 0, element_bytes = 0;
    auto close_element = [&] {
        records += element_count;
        body_bytes += element_count * element_bytes;
        element_count = element_bytes = 0;
    };
    size_t header_bytes = line.size() + 1;
    while (std::getline(in, line) && header_bytes < 65536) {
        header_bytes += line.size() + 1;
        std::istringstream words(line);
        std::string key;
        words >> key;
        if (key == "format") {
            std::string kind;
            words >> kind;
            binary = kind != "ascii";
        } else if (key == "element") {
            close_element();
            std::string name, count;
            words >> name >> count;
            char* end = nullptr;
            element_count = std::strtod(count.c_str(), &end);
            if (count.empty() || *end || !(element_count >= 0))
                return "the PLY element '" + name + "' has no count";
        } else if (key == "property") {
            std::string type, count_type;
            words >> type;
            if (type == "list")
                words >> count_type;
            element_bytes
                += binary ? double(ply_type_size(type == "list" ? count_type : type)) : 2.0;
        } else if (key == "end_header") {
            close_element();
            const double body = file_size - double(header_bytes);
            if (body_bytes > body)
                return "the PLY header declares " + format_bytes(body_bytes)
                    + " of elements but the file has " + format_bytes(std::max(0.0, body))
                    + " after it (truncated or corrupt)";
            // The importer keeps at least a 12-byte position and a face
            // record per element.
            if (!check_memory(32.0 * records,
                    "'" + path + "' (" + std::to_string(uint64_t(records)) + " PLY elements)",
                    &why))
                return why;
            return {};
        }
    }
    // No end_header: Open Asset Import 5.2 reads such a file for ever (found
    // by fuzz_mesh_input), so it is refused here.
    return "the PLY header has no end_header line in its first 64 KiB (truncated or corrupt)";
}

} // namespace

bool
read_meshes(const std::string& path, MeshList& meshes, std::string* error, MeshFrame frame)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = "cannot read '" + path + "': " + why;
        return false;
    };
    if (!is_mesh_import_file(path))
        return fail("not a mesh file (use .obj, .ply, .gltf or .glb)");
    if (const std::string problem = mesh_file_problem(path); !problem.empty())
        return fail(problem);
    Assimp::Importer importer;
    // Points and lines are not surfaces: drop them, then every face left has
    // three corners after triangulation.
    importer.SetPropertyInteger(
        AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
    const aiScene* scene = importer.ReadFile(path, aiProcess_ValidateDataStructure);
    if (!scene)
        return fail(importer.GetErrorString());
    // Debian's Open Asset Import aborts the process on an internal assertion
    // when triangulating a face with no corners or corners beyond the mesh
    // (the mesh fuzzer's third find): such faces are refused first.
    for (unsigned i = 0; i < scene->mNumMeshes; ++i) {
        const aiMesh* m = scene->mMeshes[i];
        for (unsigned f = 0; m && f < m->mNumFaces; ++f) {
            const aiFace& face = m->mFaces[f];
            bool bad = face.mNumIndices == 0 || !face.mIndices;
            for (unsigned c = 0; !bad && c < face.mNumIndices; ++c)
                bad = face.mIndices[c] >= m->mNumVertices;
            if (bad)
                return fail("face " + std::to_string(f) + " of mesh " + std::to_string(i)
                    + " has no corners or a corner beyond its " + std::to_string(m->mNumVertices)
                    + " vertices (corrupt)");
        }
    }
    scene = importer.ApplyPostProcessing(aiProcess_Triangulate | aiProcess_SortByPType);
    if (!scene)
        return fail(importer.GetErrorString());
    if (!scene->mRootNode || scene->mNumMeshes == 0)
        return fail("the file holds no mesh");
    std::vector<NodeGeometry> nodes;
    collect_nodes(scene->mRootNode, aiMatrix4x4(), nodes);
    meshes.clear();
    for (size_t k = 0; k < nodes.size(); ++k) {
        const NodeGeometry& g = nodes[k];
        Welder weld;
        weld.mesh.name = g.name.empty() ? "mesh_" + std::to_string(k) : g.name;
        for (unsigned j = 0; j < g.node->mNumMeshes; ++j) {
            const aiMesh* m = scene->mMeshes[g.node->mMeshes[j]];
            if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE))
                continue;
            // Normals go by the inverse transpose; a mirroring transform
            // (negative determinant) reverses the winding.
            aiMatrix4x4 normal_matrix = g.world_from_node;
            normal_matrix.Inverse().Transpose();
            const bool mirrored = g.world_from_node.Determinant() < 0;
            std::vector<int> local(m->mNumVertices);
            for (unsigned v = 0; v < m->mNumVertices; ++v) {
                Imath::V3f n;
                if (m->mNormals)
                    n = frame_point(normal_matrix, m->mNormals[v], frame, true);
                local[v] = weld.add(frame_point(g.world_from_node, m->mVertices[v], frame, false),
                    m->mNormals ? &n : nullptr);
            }
            for (unsigned f = 0; f < m->mNumFaces; ++f) {
                const aiFace& face = m->mFaces[f];
                if (face.mNumIndices != 3)
                    continue;
                const int a = local[face.mIndices[0]], b = local[face.mIndices[1]],
                          c = local[face.mIndices[2]];
                weld.mesh.triangles.push_back(mirrored ? Imath::V3i(a, c, b) : Imath::V3i(a, b, c));
            }
        }
        if (weld.mesh.triangles.empty())
            continue;
        if (weld.normals) {
            // A node transform with scale: normals by the inverse transpose
            // are only parallel; make them unit.
            weld.mesh.normals = std::move(weld.first_normal);
            for (Imath::V3f& n : weld.mesh.normals)
                if (n.length() > 0)
                    n.normalize();
        }
        std::string why;
        if (!check_mesh(weld.mesh, &why))
            return fail("mesh '" + weld.mesh.name + "': " + why);
        meshes.push_back(std::move(weld.mesh));
    }
    if (meshes.empty())
        return fail("the file holds no triangles (only points or lines)");
    return true;
}

} // namespace dfx
