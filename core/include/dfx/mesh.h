// SPDX-License-Identifier: Apache-2.0
// Triangle meshes: droplet geometry as it travels between operators and to the
// renderer, plus OBJ / PLY export. World frame, metres (docs/design.md §1).
#pragma once

#include <string>
#include <vector>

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

/// Read an .obj (each `o` or `g` starts a mesh; v, vn, f with v, v/t, v//n or
/// v/t/n corners, negative indices; polygons fanned into triangles) or an
/// ASCII .ply (vertex x y z [nx ny nz], face lists: one mesh). What
/// write_meshes() wrote reads back with the same positions, normals and
/// triangles; crease edges and contact vertices are not stored in these
/// formats and come back empty.
bool read_meshes(const std::string& path, MeshList& meshes, std::string* error);

} // namespace dfx
