// SPDX-License-Identifier: Apache-2.0
#include "subdivision.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>
#include <opensubdiv/sdc/crease.h>

namespace dfx {

namespace {

using namespace OpenSubdiv;

// Primvar: position + a "contact" flag (1 on the contact surface). The flag
// interpolates to exactly 1 only where every contributing vertex is contact,
// which identifies the refined base / cap and contact line.
struct Vertex {
    float v[4];
    void Clear(void* = nullptr) { v[0] = v[1] = v[2] = v[3] = 0.0f; }
    void AddWithWeight(const Vertex& src, float weight)
    {
        for (int k = 0; k < 4; ++k)
            v[k] += weight * src.v[k];
    }
};

} // namespace

bool
check_manifold(const TriangleMesh& mesh, std::string* why)
{
    // Every undirected edge, as (min, max) packed in 64 bits, once per triangle side.
    std::vector<uint64_t> edges;
    edges.reserve(mesh.triangles.size() * 3);
    for (const Imath::V3i& t : mesh.triangles)
        for (int k = 0; k < 3; ++k) {
            const uint32_t a = uint32_t(t[k]), b = uint32_t(t[(k + 1) % 3]);
            edges.push_back(uint64_t(std::min(a, b)) << 32 | std::max(a, b));
        }
    std::sort(edges.begin(), edges.end());
    for (size_t i = 0; i < edges.size();) {
        size_t j = i;
        while (j < edges.size() && edges[j] == edges[i])
            ++j;
        if (j - i > 2) {
            if (why)
                *why = "not a 2-manifold: edge (" + std::to_string(edges[i] >> 32) + ", "
                    + std::to_string(edges[i] & 0xffffffffu) + ") is shared by "
                    + std::to_string(j - i) + " triangles";
            return false;
        }
        i = j;
    }
    return true;
}

namespace {

// subdivide_mesh's steps, in its order.

// The refiner of `in`'s topology (its crease edges infinitely sharp, boundary
// edges only interpolated), not yet refined; null with a message when
// OpenSubdiv throws or rejects the topology.
std::unique_ptr<Far::TopologyRefiner>
make_refiner(const TriangleMesh& in, SubdivisionScheme scheme, std::string* error)
{
    const int nv = int(in.positions.size()), nf = int(in.triangles.size());
    std::vector<int> verts_per_face(size_t(nf), 3), face_verts(size_t(nf) * 3);
    for (int f = 0; f < nf; ++f)
        for (int k = 0; k < 3; ++k)
            face_verts[size_t(f) * 3 + k] = in.triangles[size_t(f)][k];
    std::vector<int> crease_pairs;
    std::vector<float> crease_weights;
    for (const Imath::V2i& e : in.crease_edges) {
        crease_pairs.push_back(e[0]);
        crease_pairs.push_back(e[1]);
        crease_weights.push_back(Sdc::Crease::SHARPNESS_INFINITE);
    }
    Far::TopologyDescriptor desc;
    desc.numVertices = nv;
    desc.numFaces = nf;
    desc.numVertsPerFace = verts_per_face.data();
    desc.vertIndicesPerFace = face_verts.data();
    desc.numCreases = int(crease_weights.size());
    desc.creaseVertexIndexPairs = crease_pairs.empty() ? nullptr : crease_pairs.data();
    desc.creaseWeights = crease_weights.empty() ? nullptr : crease_weights.data();

    Sdc::Options sdc;
    sdc.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    const Sdc::SchemeType type
        = scheme == SubdivisionScheme::Loop ? Sdc::SCHEME_LOOP : Sdc::SCHEME_CATMARK;
    std::unique_ptr<Far::TopologyRefiner> refiner;
    try {
        refiner.reset(Factory::Create(desc, Factory::Options(type, sdc)));
    } catch (const std::exception& e) {
        if (error)
            *error = std::string("OpenSubdiv: ") + e.what();
        return nullptr;
    }
    if (!refiner) {
        if (error)
            *error = "OpenSubdiv rejected the topology of mesh '" + in.name + "'";
        return nullptr;
    }
    return refiner;
}

// The faces of the last level as triangles (a quad split along its shorter
// diagonal, a larger face as a fan) and its infinitely sharp edges as crease
// edges; out.positions must hold the level's vertices.
void
add_refined_faces(const Far::TopologyLevel& last, TriangleMesh& out)
{
    for (int f = 0; f < last.GetNumFaces(); ++f) {
        const Far::ConstIndexArray fv = last.GetFaceVertices(f);
        if (fv.size() == 3) {
            out.triangles.emplace_back(fv[0], fv[1], fv[2]);
        } else if (fv.size() == 4) {
            // Split the quad along its shorter diagonal.
            const Imath::V3f &a = out.positions[size_t(fv[0])], &b = out.positions[size_t(fv[1])],
                             &c = out.positions[size_t(fv[2])], &d = out.positions[size_t(fv[3])];
            if ((a - c).length2() <= (b - d).length2()) {
                out.triangles.emplace_back(fv[0], fv[1], fv[2]);
                out.triangles.emplace_back(fv[0], fv[2], fv[3]);
            } else {
                out.triangles.emplace_back(fv[0], fv[1], fv[3]);
                out.triangles.emplace_back(fv[1], fv[2], fv[3]);
            }
        } else {
            for (int k = 1; k + 1 < fv.size(); ++k)
                out.triangles.emplace_back(fv[0], fv[k], fv[k + 1]);
        }
    }
    for (int e = 0; e < last.GetNumEdges(); ++e)
        if (last.GetEdgeSharpness(e) >= Sdc::Crease::SHARPNESS_INFINITE) {
            const Far::ConstIndexArray ev = last.GetEdgeVertices(e);
            out.crease_edges.emplace_back(ev[0], ev[1]);
        }
}

// Normals: limit normals (tan1 × tan2), checked against the faces'
// orientation; contact vertices take the visible side of the crease.
void
set_refined_normals(TriangleMesh& out, const std::vector<uint8_t>& is_contact,
    const std::vector<Vertex>& tan1, const std::vector<Vertex>& tan2)
{
    const int nv_out = int(out.positions.size());
    std::vector<Imath::V3d> all_faces(size_t(nv_out), Imath::V3d(0)),
        visible_faces(size_t(nv_out), Imath::V3d(0));
    for (const Imath::V3i& t : out.triangles) {
        const Imath::V3d p0(out.positions[size_t(t[0])]), p1(out.positions[size_t(t[1])]),
            p2(out.positions[size_t(t[2])]);
        const Imath::V3d an = (p1 - p0).cross(p2 - p0);
        const bool base_face
            = is_contact[size_t(t[0])] && is_contact[size_t(t[1])] && is_contact[size_t(t[2])];
        for (int k = 0; k < 3; ++k) {
            all_faces[size_t(t[k])] += an;
            if (!base_face)
                visible_faces[size_t(t[k])] += an;
        }
    }
    out.normals.resize(size_t(nv_out));
    for (int v = 0; v < nv_out; ++v) {
        Imath::V3d n;
        if (is_contact[size_t(v)]) {
            n = visible_faces[size_t(v)].length() > 0 ? visible_faces[size_t(v)]
                                                      : all_faces[size_t(v)];
        } else {
            const float *a = tan1[size_t(v)].v, *b = tan2[size_t(v)].v;
            n = Imath::V3d(a[0], a[1], a[2]).cross(Imath::V3d(b[0], b[1], b[2]));
            if (!(n.length() > 0) || !std::isfinite(n.length()))
                n = all_faces[size_t(v)];
            else if (n.dot(all_faces[size_t(v)]) < 0)
                n = -n;
        }
        out.normals[size_t(v)] = n.length() > 0 ? Imath::V3f(n.normalized()) : Imath::V3f(0, 1, 0);
    }
}

} // namespace

bool
subdivide_mesh(const TriangleMesh& in, int level, SubdivisionScheme scheme, TriangleMesh& out,
    std::string* error)
{
    if (level <= 0) {
        out = in;
        return true;
    }
    const int nv = int(in.positions.size()), nf = int(in.triangles.size());
    if (nv == 0 || nf == 0) {
        out = in;
        return true;
    }
    // OpenSubdiv's Far accepts some non-manifold topology and refines it into
    // something undefined; refuse it with a message instead.
    std::string why;
    if (!check_manifold(in, &why)) {
        if (error)
            *error = "OpenSubdiv needs a manifold mesh: " + why;
        return false;
    }
    std::unique_ptr<Far::TopologyRefiner> refiner = make_refiner(in, scheme, error);
    if (!refiner)
        return false;
    Far::TopologyRefiner::UniformOptions uniform(level);
    uniform.fullTopologyInLastLevel = true; // required by PrimvarRefiner::Limit
    refiner->RefineUniform(uniform);

    std::vector<uint8_t> contact(size_t(nv), 0);
    for (int v : in.contact_vertices)
        if (v >= 0 && v < nv)
            contact[size_t(v)] = 1;
    std::vector<Vertex> buffer(size_t(refiner->GetNumVerticesTotal()));
    for (int v = 0; v < nv; ++v) {
        const Imath::V3f& p = in.positions[size_t(v)];
        buffer[size_t(v)] = { { p.x, p.y, p.z, contact[size_t(v)] ? 1.0f : 0.0f } };
    }
    Far::PrimvarRefiner primvar(*refiner);
    Vertex* src = buffer.data();
    for (int l = 1; l <= level; ++l) {
        Vertex* dst = src + refiner->GetLevel(l - 1).GetNumVertices();
        primvar.Interpolate(l, src, dst);
        src = dst;
    }
    const Far::TopologyLevel& last = refiner->GetLevel(level);
    const int nv_out = last.GetNumVertices();
    const size_t nv_out_size = size_t(nv_out);
    std::vector<Vertex> limit(nv_out_size), tan1(nv_out_size), tan2(nv_out_size);
    primvar.Limit(src, limit, tan1, tan2);

    out = TriangleMesh();
    out.name = in.name;
    out.positions.resize(size_t(nv_out));
    std::vector<uint8_t> is_contact(size_t(nv_out), 0);
    for (int v = 0; v < nv_out; ++v) {
        const float* p = limit[size_t(v)].v;
        out.positions[size_t(v)] = Imath::V3f(p[0], p[1], p[2]);
        // Interpolated (not limit) flag: exactly 1 only on contact children.
        is_contact[size_t(v)] = src[v].v[3] > 1.0f - 1e-5f;
        if (is_contact[size_t(v)])
            out.contact_vertices.push_back(v);
    }
    add_refined_faces(last, out);
    set_refined_normals(out, is_contact, tan1, tan2);
    return true;
}

} // namespace dfx
