// SPDX-License-Identifier: Apache-2.0
// Triangle meshes: droplet geometry as it travels between operators and to the
// renderer; import from OBJ / PLY / glTF (libassimp) and OBJ / PLY export. World frame, metres
// (docs/design.md §1).
#pragma once

#include <string>
#include <vector>

#include <Imath/ImathMatrix.h>
#include <Imath/ImathVec.h>

namespace dfx {

struct TriangleMesh {
    std::string name;
    std::vector<Imath::V3f> positions;
    std::vector<Imath::V3f> normals; ///< per vertex, unit; empty = flat shading
    std::vector<Imath::V3i> triangles; ///< counter-clockwise seen from outside
    /// Vertex index pairs of edges that must stay sharp (the contact line).
    std::vector<Imath::V2i> crease_edges;
    /// Vertices that lie on the surface the droplet rests on / hangs from.
    std::vector<int> contact_vertices;
};

using MeshList = std::vector<TriangleMesh>;

/// Every undirected edge is shared by exactly two triangles, used once in each
/// direction (so the surface is closed and consistently oriented).
bool is_watertight(const TriangleMesh& mesh, std::string* why = nullptr);
/// Signed volume by the divergence theorem; positive for outward orientation.
double signed_volume(const TriangleMesh& mesh);
/// Area-weighted vertex normals from the triangles.
void compute_vertex_normals(TriangleMesh& mesh);
/// Σ over triangles [first, last) of (p1 − p0) × (p2 − p0) (twice the area
/// times the unit normal), added to each of the triangle's vertices: the
/// unnormalised area-weighted vertex normals of that range of faces. `sum`
/// gets one entry per vertex.
std::vector<Imath::V3d> area_weighted_normal_sums(
    const TriangleMesh& mesh, size_t first, size_t last);

/// Write all meshes to one .obj or .ply (chosen by extension), atomically.
bool write_meshes(const MeshList& meshes, const std::string& path, std::string* error);
/// Write them to exactly `file` (a temporary), in the format of `target`'s
/// extension; messages name `target`.
bool write_meshes_file(
    const MeshList& meshes, const std::string& file, const std::string& target, std::string* error);

/// The up axis of a mesh file's coordinates. DropletFX's world is +Y up
/// (docs/design.md §1); a Z-up file (Blender's world, 3ds Max, most CAD) is
/// turned by (x, y, z) → (x, z, −y), the rotation Blender's own exporters
/// apply with their default axes (forward −Z, up +Y).
enum class MeshFrame { YUp, ZUp };

/// "yup" / "zup" (case-insensitive) → MeshFrame; false for anything else.
bool parse_mesh_frame(const std::string& text, MeshFrame& frame);

/// File extensions read_meshes() takes: .obj, .ply (ASCII or binary), .gltf,
/// .glb. write_meshes() writes .obj and .ply.
bool is_mesh_import_file(const std::string& path);

/// Read a mesh file with Open Asset Import (libassimp): .obj, .ply, .gltf,
/// .glb. Each node of the file's scene graph that holds geometry becomes one
/// mesh (its meshes merged, named after the node), in world coordinates (the
/// node transforms applied), then turned by `frame`. Polygons are fanned into
/// triangles, corners with equal positions are welded (formats store a vertex
/// per face corner), and per-vertex normals are kept when every corner of a
/// welded vertex agrees (else the mesh is flat shaded). Every mesh must pass
/// check_mesh(); an error names the file and the mesh. Vertices come in the
/// order they first appear in the faces; crease edges and contact vertices
/// are not stored in these formats and come back empty.
bool read_meshes(const std::string& path, MeshList& meshes, std::string* error,
    MeshFrame frame = MeshFrame::YUp);

/// What a droplet mesh must be to be ray traced as water: triangles, every
/// position and normal finite, no degenerate triangle (twice its area below
/// 1e-12 × the squared bounding-box diagonal), closed and consistently
/// oriented (is_watertight), the faces outward (positive signed_volume), and
/// no given vertex normal pointing against every face of its vertex. False with the
/// reason in `why`.
bool check_mesh(const TriangleMesh& mesh, std::string* why);

/// Apply the rigid transform `to_from_from` (column-vector convention,
/// m[row][col], translation in the last column) to positions; normals turn
/// with its rotation.
void transform_meshes(MeshList& meshes, const Imath::M44d& to_from_from);

} // namespace dfx
