// SPDX-License-Identifier: Apache-2.0
#include "resting_mesh.h"

#include <algorithm>
#include <atomic>
#include <cmath>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <array>

#include <dfx/blur.h>
#include <dfx/layouts.h>
#include <dfx/parallel.h>

#include <OpenImageIO/strutil.h>

#include "edt.h"
#include <dfx/constants.h>

using OIIO::ImageBuf;

namespace dfx {

// ---------------------------------------------------------------------------
// Resting droplets: height field → closed mesh
// ---------------------------------------------------------------------------

namespace {

struct Component {
    int label = 0;
    int x0 = 0, y0 = 0, x1 = -1, y1 = -1;
    long long area = 0;
};

enum class MeshStatus { Ok, OffProxy, Empty };

struct ComponentResult {
    TriangleMesh mesh;
    MeshStatus status = MeshStatus::Empty;
    bool coarsened = false;
    double height_integral = 0;
    double volume_factor = 1;
};

/// Continuous field sampled at pixel centres of a local window, bilinear.
struct LocalField {
    int x0 = 0, y0 = 0, width = 0, height = 0;
    std::vector<float> values;
    double at(double px, double py) const
    {
        const double fx = px - 0.5 - x0, fy = py - 0.5 - y0;
        const int ix = std::clamp(int(std::floor(fx)), 0, width - 2);
        const int iy = std::clamp(int(std::floor(fy)), 0, height - 2);
        const double tx = std::clamp(fx - ix, 0.0, 1.0), ty = std::clamp(fy - iy, 0.0, 1.0);
        auto v = [&](int x, int y) { return double(values[size_t(y) * width + x]); };
        return (1 - ty) * ((1 - tx) * v(ix, iy) + tx * v(ix + 1, iy))
            + ty * ((1 - tx) * v(ix, iy + 1) + tx * v(ix + 1, iy + 1));
    }
};

/// One droplet of the height field: its component and the label image.
struct DropletPixels {
    const Component& comp;
    const std::vector<float>& height_px;
    const std::vector<int32_t>& labels;
    int W, H;

    int label_at(int x, int y) const
    {
        return (x >= 0 && y >= 0 && x < W && y < H) ? labels[size_t(y) * W + x] : 0;
    }
    bool mine(int x, int y) const { return label_at(x, y) == comp.label; }
    double height(int x, int y) const { return double(height_px[size_t(y) * W + x]); }
};

// Step 1: every droplet pixel must lie on the proxy; the mean depth gives the
// footprint s (metres per pixel). Also the oracle integral Σ h·s·A_pixel for
// the report. False (status set) when the droplet is off the proxy or empty.
bool
droplet_footprint(const DropletPixels& d, const ProxySurface& proxy, const RestingSettings& options,
    double& s, ComponentResult& result)
{
    const Camera& cam = proxy.camera();
    const Component& comp = d.comp;
    double depth_sum = 0;
    long long count = 0;
    for (int y = comp.y0; y <= comp.y1; ++y)
        for (int x = comp.x0; x <= comp.x1; ++x) {
            if (!d.mine(x, y))
                continue;
            if (proxy.coverage(x, y) < options.min_coverage) {
                result.status = MeshStatus::OffProxy;
                return false;
            }
            depth_sum += -apply(cam.camera_from_world, proxy.position_at(x, y)).z;
            ++count;
        }
    if (count == 0)
        return false;
    s = cam.pixel_footprint(depth_sum / double(count));
    for (int y = comp.y0; y <= comp.y1; ++y)
        for (int x = comp.x0; x <= comp.x1; ++x) {
            if (!d.mine(x, y))
                continue;
            // Pixel preimage area on the surface: dist²·Ω / cos θ, Ω ≈ cos³φ / f².
            const Imath::V3d p = proxy.position_at(x, y), n = proxy.normal_at(x, y);
            const Imath::V3d ray = cam.ray_direction(x + 0.5, y + 0.5);
            const double cos_phi = -apply(cam.camera_from_world, ray).z;
            const double omega
                = cos_phi * cos_phi * cos_phi / (cam.focal_pixels * cam.focal_pixels);
            const double area = p.length2() * omega / std::max(1e-6, std::abs(ray.dot(n)));
            result.height_integral += d.height(x, y) * s * area;
        }
    return true;
}

// Step 2: the cage grid step: ~cells_per_radius cells across the droplet's
// half-width d_max ≈ peak height / aspect (the height field's metadata; never
// more than the equivalent radius √(area/π)), enlarged so the cage stays under
// max_vertices (`coarsened`).
int
cage_cell(const DropletPixels& d, const RestingSettings& options, double aspect, bool& coarsened)
{
    const Component& comp = d.comp;
    double peak = 0;
    for (int y = comp.y0; y <= comp.y1; ++y)
        for (int x = comp.x0; x <= comp.x1; ++x)
            if (d.mine(x, y))
                peak = std::max(peak, d.height(x, y));
    const double r_eq = std::sqrt(double(comp.area) / k_pi);
    const double half_width = std::min(r_eq, peak / std::max(1e-3, aspect));
    int cell = options.cell > 0
        ? options.cell
        : std::clamp(
            int(std::lround(half_width / std::max(0.5f, options.cells_per_radius))), 1, 64);
    const int bound_cell
        = int(std::ceil(std::sqrt(2.0 * double(comp.area) / std::max(16, options.max_vertices))));
    if (bound_cell > cell) {
        cell = bound_cell;
        coarsened = true;
    }
    return cell;
}

// Steps 3 to 6: the cage over one droplet — nodes at pixel centres every
// `cell` pixels (one outside node each side), the sub-pixel contour, the
// vertices made lazily (top and base per inside node, one per crossing edge)
// and marching squares cell by cell.
class DropletCage {
public:
    DropletCage(const DropletPixels& d, const ProxySurface& proxy, const RestingSettings& options,
        double s, int cell)
        : m_d(d)
        , m_proxy(proxy)
        , m_options(options)
        , m_s(s)
        , m_cell(cell)
        , m_ox(d.comp.x0 - cell)
        , m_oy(d.comp.y0 - cell)
        , m_gw((d.comp.x1 - m_ox) / cell + 2)
        , m_gh((d.comp.y1 - m_oy) / cell + 2)
    {
        // 3. Which nodes lie on the droplet.
        m_inside.assign(size_t(m_gw) * m_gh, 0);
        for (int j = 0; j < m_gh; ++j)
            for (int i = 0; i < m_gw; ++i)
                m_inside[size_t(j) * m_gw + i] = d.mine(node_x(i), node_y(j));
        contour_field();
        rim_distances();
        const size_t nodes = m_inside.size();
        m_top_id.assign(nodes, -1), m_base_id.assign(nodes, -1);
        m_cross_h.assign(nodes, -1), m_cross_v.assign(nodes, -1);
    }

    // 6. Marching squares, cell by cell. Corners in image order c0 (i,j),
    //    c1 (i+1,j), c2 (i+1,j+1), c3 (i,j+1) (clockwise on screen); the top
    //    is emitted reversed (counter-clockwise seen from the camera, outward),
    //    the base in image order (outward on the far side).
    void triangulate()
    {
        for (int j = 0; j + 1 < m_gh; ++j)
            for (int i = 0; i + 1 < m_gw; ++i)
                triangulate_cell(i, j);
    }

    TriangleMesh mesh;
    std::vector<Imath::V3i> top_triangles, base_triangles;
    std::vector<Imath::V3d> base_normal; ///< per vertex, for the base normals
    std::vector<uint8_t> is_base;
    std::vector<Imath::V3d> top_offset; ///< h·s·n of each vertex (0 on the base)
    bool off_proxy = false;

private:
    int node_x(int i) const { return m_ox + i * m_cell; }
    int node_y(int j) const { return m_oy + j * m_cell; }

    // 4. Contour field: the droplet mask blurred a little, minus 0.5.
    void contour_field()
    {
        m_phi.x0 = m_ox;
        m_phi.y0 = m_oy;
        m_phi.width = (m_gw - 1) * m_cell + 1;
        m_phi.height = (m_gh - 1) * m_cell + 1;
        m_phi.values.assign(size_t(m_phi.width) * m_phi.height, 0.0f);
        for (int y = 0; y < m_phi.height; ++y)
            for (int x = 0; x < m_phi.width; ++x)
                m_phi.values[size_t(y) * m_phi.width + x]
                    = m_d.mine(m_ox + x, m_oy + y) ? 1.0f : 0.0f;
        gaussian_blur(m_phi.values, m_phi.width, m_phi.height,
            std::max(double(m_options.contour_sigma), 0.35 * m_cell), 1);
        for (float& v : m_phi.values)
            v -= 0.5f;
    }

    // Node heights. On a coarse cage (cell > 1) the droplet's steep rim (the
    // g^(1/n) profile is almost vertical at the contact line) cannot follow the
    // sub-pixel contour: rim nodes lie anywhere from 0.15 to 1 cell inside it,
    // and their full heights would form a ragged cliff. So heights are ramped
    // down linearly over one cell from the contact line,
    //   h_node = h · clamp((d − 0.5) / cell, 0, 1),
    // d = exact EDT of the droplet mask at the node (0.5 px = pixel centre to
    // the mask edge). preserve_volume restores the volume.
    void rim_distances()
    {
        std::vector<uint8_t> local_mask(size_t(m_phi.width) * m_phi.height, 0);
        for (int y = 0; y < m_phi.height; ++y)
            for (int x = 0; x < m_phi.width; ++x)
                local_mask[size_t(y) * m_phi.width + x] = m_d.mine(m_ox + x, m_oy + y);
        if (m_cell > 1)
            squared_distance_transform(
                local_mask.data(), m_phi.width, m_phi.height, m_node_distance2, 1);
    }
    double height_at_node(int i, int j) const
    {
        const double h = m_d.height(node_x(i), node_y(j));
        if (m_cell <= 1)
            return h;
        const double d
            = std::sqrt(m_node_distance2[size_t(j * m_cell) * m_phi.width + size_t(i * m_cell)]);
        return h * std::clamp((d - 0.5) / m_cell, 0.0, 1.0);
    }

    // 5. Vertices.
    int add_vertex(const Imath::V3d& p, const Imath::V3d& n, bool base)
    {
        mesh.positions.emplace_back(p);
        base_normal.push_back(-n);
        is_base.push_back(base);
        top_offset.emplace_back(0.0);
        return int(mesh.positions.size()) - 1;
    }
    void sample(double px, double py, Imath::V3d& p, Imath::V3d& n)
    {
        if (!m_proxy.sample(px, py, p, n, m_options.min_coverage)) {
            off_proxy = true;
            p = Imath::V3d(0);
            n = Imath::V3d(0, 0, 1);
        }
        p += double(m_options.lift) * m_s * n;
    }
    int node_top(int i, int j)
    {
        constexpr double min_height_px = 0.05;
        int& id = m_top_id[size_t(j) * m_gw + i];
        if (id < 0) {
            const int x = node_x(i), y = node_y(j);
            Imath::V3d p, n;
            sample(x + 0.5, y + 0.5, p, n);
            const double h = std::max(min_height_px, height_at_node(i, j));
            id = add_vertex(p + h * m_s * n, n, false);
            top_offset[size_t(id)] = h * m_s * n;
        }
        return id;
    }
    int node_base(int i, int j)
    {
        int& id = m_base_id[size_t(j) * m_gw + i];
        if (id < 0) {
            Imath::V3d p, n;
            sample(node_x(i) + 0.5, node_y(j) + 0.5, p, n);
            id = add_vertex(p, n, true);
        }
        return id;
    }
    // Crossing on the edge between node a (inside) and node b (outside):
    // bisection of the contour field along the edge, signs forced at the ends.
    int crossing(int ia, int ja, int ib, int jb, int& id)
    {
        if (id >= 0)
            return id;
        const double ax = node_x(ia) + 0.5, ay = node_y(ja) + 0.5;
        const double bx = node_x(ib) + 0.5, by = node_y(jb) + 0.5;
        double lo = 0.0, hi = 1.0;
        for (int it = 0; it < 18; ++it) { // 2^-18 of a cell
            const double mid = 0.5 * (lo + hi);
            (m_phi.at(ax + mid * (bx - ax), ay + mid * (by - ay)) > 0.0 ? lo : hi) = mid;
        }
        // Keep the crossing at least 0.15 px (and 0.15 cell) from the nodes: no
        // sliver triangles, and on coarse cages the contour stays within 0.15 px.
        const double t_min = std::min(0.15, 0.15 / m_cell);
        const double t = std::clamp(0.5 * (lo + hi), t_min, 1.0 - t_min);
        Imath::V3d p, n;
        sample(ax + t * (bx - ax), ay + t * (by - ay), p, n);
        id = add_vertex(p, n, true);
        return id;
    }

    struct PolyVertex {
        int top, base;
        bool contour;
    };
    void triangulate_cell(int i, int j)
    {
        const int ci[4] = { i, i + 1, i + 1, i }, cj[4] = { j, j, j + 1, j + 1 };
        bool in[4];
        int n_in = 0;
        for (int k = 0; k < 4; ++k)
            n_in += in[k] = m_inside[size_t(cj[k]) * m_gw + ci[k]];
        if (n_in == 0)
            return;
        PolyVertex poly[8];
        int np = 0;
        for (int k = 0; k < 4; ++k) {
            const int k1 = (k + 1) % 4;
            if (in[k])
                poly[np++] = { node_top(ci[k], cj[k]), node_base(ci[k], cj[k]), false };
            if (in[k] != in[k1]) {
                // Edge k: 0 = c0c1 (h,j), 1 = c1c2 (v,i+1), 2 = c3c2 (h,j+1), 3 = c0c3 (v,i)
                int* slot = nullptr;
                switch (k) {
                case 0:
                    slot = &m_cross_h[size_t(j) * m_gw + i];
                    break;
                case 1:
                    slot = &m_cross_v[size_t(j) * m_gw + i + 1];
                    break;
                case 2:
                    slot = &m_cross_h[size_t(j + 1) * m_gw + i];
                    break;
                default:
                    slot = &m_cross_v[size_t(j) * m_gw + i];
                    break;
                }
                const int a = in[k] ? k : k1, b = in[k] ? k1 : k;
                const int id = crossing(ci[a], cj[a], ci[b], cj[b], *slot);
                poly[np++] = { id, id, true };
            }
        }
        auto emit = [&](const PolyVertex& a, const PolyVertex& b, const PolyVertex& c) {
            top_triangles.emplace_back(a.top, c.top, b.top);
            base_triangles.emplace_back(a.base, b.base, c.base);
        };
        if (n_in == 4) {
            auto h = [&](int k) { return height_at_node(ci[k], cj[k]); };
            if (std::abs(h(0) - h(2)) <= std::abs(h(1) - h(3))) {
                emit(poly[0], poly[1], poly[2]);
                emit(poly[0], poly[2], poly[3]);
            } else {
                emit(poly[0], poly[1], poly[3]);
                emit(poly[1], poly[2], poly[3]);
            }
        } else {
            for (int k = 1; k + 1 < np; ++k)
                emit(poly[0], poly[k], poly[k + 1]);
            for (int k = 0; k < np; ++k) {
                const PolyVertex &a = poly[k], &b = poly[(k + 1) % np];
                if (a.contour && b.contour)
                    mesh.crease_edges.emplace_back(a.top, b.top);
            }
        }
    }

    const DropletPixels& m_d;
    const ProxySurface& m_proxy;
    const RestingSettings& m_options;
    const double m_s;
    const int m_cell, m_ox, m_oy, m_gw, m_gh;
    std::vector<uint8_t> m_inside;
    LocalField m_phi;
    std::vector<double> m_node_distance2;
    std::vector<int> m_top_id, m_base_id, m_cross_h, m_cross_v;
};

// Step 7: the closed mesh from the cage — outward winding, the volume
// restored (preserve_volume), normals: top and contour vertices from the top
// faces (area weighted; the contact crease is not averaged across), base
// vertices −N.
void
close_mesh(DropletCage& cage, const RestingSettings& options, ComponentResult& result)
{
    TriangleMesh& mesh = cage.mesh;
    mesh.triangles = cage.top_triangles;
    mesh.triangles.insert(
        mesh.triangles.end(), cage.base_triangles.begin(), cage.base_triangles.end());
    // A proxy whose normals face away from the camera mirrors the winding.
    const bool flipped = signed_volume(mesh) < 0.0;
    if (flipped)
        for (Imath::V3i& t : mesh.triangles)
            std::swap(t[1], t[2]);

    // Volume: scale the heights so the mesh holds the height-field integral.
    if (options.preserve_volume && result.height_integral > 0.0) {
        const double volume = signed_volume(mesh);
        if (volume > 0.0) {
            const double factor = std::clamp(result.height_integral / volume, 0.8, 1.25);
            for (size_t v = 0; v < mesh.positions.size(); ++v)
                mesh.positions[v] = Imath::V3f(
                    Imath::V3d(mesh.positions[v]) + (factor - 1.0) * cage.top_offset[v]);
            result.volume_factor = factor;
        }
    }

    const std::vector<Imath::V3d> sum
        = area_weighted_normal_sums(mesh, 0, cage.top_triangles.size());
    mesh.normals.resize(mesh.positions.size());
    for (size_t v = 0; v < mesh.positions.size(); ++v) {
        const bool pure_base = cage.is_base[v] && sum[v].length() == 0.0;
        const Imath::V3d n
            = pure_base ? (flipped ? -cage.base_normal[v] : cage.base_normal[v]) : sum[v];
        mesh.normals[v] = n.length() > 0 ? Imath::V3f(n.normalized()) : Imath::V3f(0, 0, 1);
        if (cage.is_base[v])
            mesh.contact_vertices.push_back(int(v));
    }
}

// One droplet, steps 1 to 7.
ComponentResult
mesh_component(const Component& comp, const std::vector<float>& height_px,
    const std::vector<int32_t>& labels, int W, int H, const ProxySurface& proxy,
    const RestingSettings& options, double aspect)
{
    ComponentResult result;
    const DropletPixels droplet { comp, height_px, labels, W, H };
    double s = 0;
    if (!droplet_footprint(droplet, proxy, options, s, result))
        return result;
    const int cell = cage_cell(droplet, options, aspect, result.coarsened);
    DropletCage cage(droplet, proxy, options, s, cell);
    cage.triangulate();
    if (cage.off_proxy) {
        result.status = MeshStatus::OffProxy;
        return result;
    }
    if (cage.top_triangles.empty())
        return result;
    close_mesh(cage, options, result);
    result.mesh = std::move(cage.mesh);
    result.mesh.name = "resting_" + std::to_string(comp.label);
    result.status = MeshStatus::Ok;
    return result;
}

} // namespace

namespace {

// The report in words (the host prints warnings, and infos with -v).
void
add_warnings(RestingResult& out, const RestingSettings& options)
{
    const RestingReport& report = out.report;
    if (report.off_proxy > 0) {
        std::string list;
        for (size_t k = 0; k < report.skipped_labels.size() && k < 12; ++k)
            list += (k ? ", " : "") + std::to_string(report.skipped_labels[k]);
        out.warnfmt("{} droplet(s) lie (partly) outside the proxy (coverage < {}): skipped "
                    "(labels {}{})",
            report.off_proxy, options.min_coverage, list,
            report.skipped_labels.size() > 12 ? ", ..." : "");
    }
    if (report.coarsened > 0)
        out.warnfmt("{} droplet(s) would exceed max_vertices={}: their cage grid was coarsened "
                    "to keep memory bounded",
            report.coarsened, options.max_vertices);
}

} // namespace

const ParamTable<RestingSettings>&
resting_params()
{
    using S = RestingSettings;
    static const auto table
        = ParamTable<S>()
              .add("cell", &S::cell, "cage grid step in pixels (0 = auto)", 0, 256)
              .add("cells_per_radius", &S::cells_per_radius,
                  "auto cell: cells across the droplet's half-width d_max (= peak height / aspect)",
                  1, 200)
              .add("max_vertices", &S::max_vertices,
                  "per droplet; the cell grows to stay below (memory bound)", 64, 1e8)
              .add("min_coverage", &S::min_coverage,
                  "proxy coverage required under every droplet pixel", 0.0, 1.0)
              .add("contour_sigma", &S::contour_sigma,
                  "blur (pixels) of the mask that places the sub-pixel contact line", 0.0, 10.0)
              .add("preserve_volume", &S::preserve_volume,
                  "rescale each droplet's heights so its volume equals the height-field integral",
                  0, 1)
              .add("lift", &S::lift, "offset of the droplet along the proxy normal, in pixels",
                  -10.0, 10.0);
    return table;
}

bool
build_resting_meshes(RestingResult& out, const ProxySurface& proxy, const ImageBuf& heightfield,
    const RestingSettings& options, int nthreads)
{
    RestingReport& report = out.report;
    report = RestingReport();
    std::string err;
    std::string* error = &err;
    const OIIO::ImageSpec& spec = heightfield.spec();
    std::array<int, 2> channel;
    if (!find_layout_channels(spec, k_heightfield_layout, channel, error)) {
        out.error("the height field " + err);
        return false;
    }
    const int ch_height = channel[k_heightfield_height], ch_label = channel[k_heightfield_label];
    const std::string units = spec.get_string_attribute("dfx:height_units", "pixels");
    if (units != "pixels") {
        out.error("height units '" + units + "' are not supported (expected \"pixels\")");
        return false;
    }
    const int W = spec.width, H = spec.height;
    if (W != proxy.width() || H != proxy.height()) {
        out.errorfmt("the height field is {}x{} but the proxy is {}x{}", W, H, proxy.width(),
            proxy.height());
        return false;
    }
    const size_t npix = size_t(W) * H;
    std::vector<float> all(npix * spec.nchannels);
    heightfield.get_pixels(heightfield.roi(), OIIO::TypeFloat, all.data());
    std::vector<float> height_px(npix);
    std::vector<int32_t> labels(npix);
    int max_label = 0;
    for (size_t i = 0; i < npix; ++i) {
        const float h = all[i * spec.nchannels + ch_height];
        const float l = all[i * spec.nchannels + ch_label];
        if (!std::isfinite(h) || h < 0.0f || !std::isfinite(l) || l < 0.0f || l > 1.6e7f) {
            out.errorfmt(
                "the height field has an invalid value at pixel ({}, {}): height {}, label {}",
                i % W, i / W, h, l);
            return false;
        }
        height_px[i] = h;
        labels[i] = int32_t(std::lround(l));
        max_label = std::max(max_label, labels[i]);
    }
    all.clear();
    all.shrink_to_fit();
    std::vector<Component> components(size_t(max_label) + 1);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const int l = labels[size_t(y) * W + x];
            if (!l)
                continue;
            Component& c = components[size_t(l)];
            if (c.area == 0) {
                c.label = l;
                c.x0 = c.x1 = x;
                c.y0 = c.y1 = y;
            }
            c.x0 = std::min(c.x0, x);
            c.x1 = std::max(c.x1, x);
            c.y0 = std::min(c.y0, y);
            c.y1 = std::max(c.y1, y);
            ++c.area;
        }
    std::vector<Component> todo;
    for (const Component& c : components)
        if (c.area > 0)
            todo.push_back(c);

    const double aspect = spec.get_float_attribute("dfx:heightfield_aspect", 0.6f);
    std::vector<ComponentResult> results(todo.size());
    std::atomic<size_t> done { 0 };
    auto work = [&] {
        tbb::parallel_for(size_t(0), todo.size(), [&](size_t k) {
            results[k] = mesh_component(todo[k], height_px, labels, W, H, proxy, options, aspect);
            const size_t d = ++done;
            if (options.progress && (d % 16 == 0 || d == todo.size()))
                options.progress(double(d) / double(todo.size()));
        });
    };
    run_with_threads(nthreads, work);
    // Gather in label order (deterministic whatever the thread count).
    for (size_t k = 0; k < results.size(); ++k) {
        ComponentResult& r = results[k];
        if (r.status == MeshStatus::OffProxy) {
            ++report.off_proxy;
            report.skipped_labels.push_back(todo[k].label);
            continue;
        }
        if (r.status != MeshStatus::Ok)
            continue;
        report.coarsened += r.coarsened;
        report.height_integral += r.height_integral;
        if (std::abs(r.volume_factor - 1.0) > std::abs(report.worst_volume_factor - 1.0))
            report.worst_volume_factor = r.volume_factor;
        ++report.droplets;
        out.meshes.push_back(std::move(r.mesh));
    }
    add_warnings(out, options);
    return true;
}

} // namespace dfx
