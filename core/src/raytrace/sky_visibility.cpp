// SPDX-License-Identifier: Apache-2.0
// Sky visibility and proxy interreflection (dfx/sky_visibility.h, docs/design.md §6.6).
#include <dfx/sky_visibility.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/parallel.h>
#include <dfx/raytrace.h>
#include <dfx/sampling.h>

namespace dfx {

using Imath::V3f;

struct ProxyOccluder::Impl {
    rt::Device device;
    std::unique_ptr<rt::Scene> scene;
    std::vector<float> vertices; // xyz per pixel + 1 padding
    std::vector<uint32_t> indices;
    const ProxyPixels* proxy = nullptr;
    uint64_t seed = 0;
};

ProxyOccluder::ProxyOccluder()
    : m_impl(new Impl)
{
}

ProxyOccluder::~ProxyOccluder()
{
    delete m_impl;
}

size_t
ProxyOccluder::triangles() const
{
    return m_impl->indices.size() / 3;
}

int
ProxyOccluder::width() const
{
    return m_impl->proxy ? m_impl->proxy->width : 0;
}

bool
ProxyOccluder::build(
    const ProxyPixels& proxy, const SkyVisibilityOptions& options, std::string& error)
{
    Impl& m = *m_impl;
    m.proxy = &proxy;
    m.seed = options.seed;
    if (!m.device.ok()) {
        error = "Embree: could not create a device: " + m.device.take_errors();
        return false;
    }
    const int W = proxy.width, H = proxy.height;
    // One vertex per pixel (its centre's world position), used or not.
    m.vertices.assign(size_t(W) * H * 3 + 1, 0.0f);
    std::vector<float> depth(size_t(W) * H, 0.0f);
    for (size_t i = 0; i < size_t(W) * H; ++i) {
        for (int c = 0; c < 3; ++c)
            m.vertices[3 * i + c] = proxy.position[3 * i + c];
        const V3f P(proxy.position[3 * i], proxy.position[3 * i + 1], proxy.position[3 * i + 2]);
        const float d = P.length();
        depth[i] = (proxy.coverage[i] > 0.0f && std::isfinite(d) && d > 0.0f) ? d : 0.0f;
    }
    m.indices.clear();
    const float jump = 1.0f + options.max_depth_jump;
    for (int y = 0; y + 1 < H; ++y)
        for (int x = 0; x + 1 < W; ++x) {
            const uint32_t i00 = uint32_t(y * W + x), i10 = i00 + 1, i01 = i00 + uint32_t(W),
                           i11 = i01 + 1;
            float lo = depth[i00], hi = depth[i00];
            for (uint32_t i : { i10, i01, i11 })
                lo = std::min(lo, depth[i]), hi = std::max(hi, depth[i]);
            if (!(lo > 0.0f) || hi > jump * lo)
                continue;
            m.indices.insert(m.indices.end(), { i00, i01, i10, i10, i01, i11 });
        }
    m.scene = std::make_unique<rt::Scene>(m.device);
    if (!m.indices.empty())
        m.scene->add_triangles(0, m.vertices, size_t(W) * H, m.indices);
    m.scene->commit();
    const std::string errors = m.device.take_errors();
    if (!errors.empty()) {
        error = "the proxy mesh for the sky visibility: " + errors;
        return false;
    }
    return true;
}

void
ProxyOccluder::gather(int x, int y, int rays, const float* radiance, float& visibility,
    std::array<float, 3>& bounce, int& hits) const
{
    const Impl& m = *m_impl;
    const ProxyPixels& px = *m.proxy;
    const size_t i = size_t(y) * px.width + x;
    visibility = 1.0f;
    bounce = { 0.0f, 0.0f, 0.0f };
    hits = 0;
    V3f n(px.normal[3 * i], px.normal[3 * i + 1], px.normal[3 * i + 2]);
    const V3f P(px.position[3 * i], px.position[3 * i + 1], px.position[3 * i + 2]);
    const float len = n.length();
    if (!(px.coverage[i] > 0.0f) || !std::isfinite(len) || len < 1e-6f || rays <= 0
        || m.indices.empty())
        return;
    n /= len;
    // Off the surface by 1e-3 of the distance to the nearest neighbouring pixel's position (the
    // mesh is the surface's chords; 1e-4 of the depth without a neighbour), then a few
    // ULPs (Ray Tracing Gems ch. 6).
    float spacing = std::numeric_limits<float>::infinity();
    for (const int d : { 1, -1 }) {
        const int xs = x + d, ys = y + d;
        if (xs >= 0 && xs < px.width && px.coverage[size_t(y) * px.width + xs] > 0.0f) {
            const size_t j = size_t(y) * px.width + xs;
            spacing = std::min(spacing,
                (V3f(px.position[3 * j], px.position[3 * j + 1], px.position[3 * j + 2]) - P)
                    .length());
        }
        if (ys >= 0 && ys < px.height && px.coverage[size_t(ys) * px.width + x] > 0.0f) {
            const size_t j = size_t(ys) * px.width + x;
            spacing = std::min(spacing,
                (V3f(px.position[3 * j], px.position[3 * j + 1], px.position[3 * j + 2]) - P)
                    .length());
        }
    }
    const float eps
        = std::isfinite(spacing) && spacing > 0.0f ? 1e-3f * spacing : 1e-4f * P.length();
    const V3f org = rt::offset_ray_origin(P + n * eps, n);
    const float r1 = random01(m.seed, 1, i, 0), r2 = random01(m.seed, 1, i, 1);
    std::array<double, 3> sum { 0, 0, 0 };
    int escaped = 0;
    for (int k = 0; k < rays; ++k) {
        float u1, u2;
        hammersley_rotated(k, rays, r1, r2, u1, u2);
        const V3f dir = sample_cosine(n, u1, u2);
        const rt::Hit h = rt::intersect(m.scene->get(), org, dir);
        if (!h.valid) {
            ++escaped;
            continue;
        }
        ++hits;
        if (!radiance)
            continue;
        const uint32_t* tri = &m.indices[3 * size_t(h.prim)];
        const float w[3] = { 1.0f - h.u - h.v, h.u, h.v };
        for (int v = 0; v < 3; ++v)
            for (int c = 0; c < 3; ++c) {
                const float L = radiance[3 * size_t(tri[v]) + c];
                if (std::isfinite(L))
                    sum[c] += double(w[v]) * L;
            }
    }
    visibility = float(escaped) / float(rays);
    for (int c = 0; c < 3; ++c)
        bounce[c] = float(k_pi_f * sum[c] / rays);
}

void
gather_sky_visibility(const ProxyOccluder& occluder, const std::vector<int>& pixels, int rays,
    const float* radiance, SkyVisibilityResult& out, int nthreads)
{
    const size_t n = pixels.size();
    out.visibility.assign(n, 1.0f);
    out.bounce.assign(n, { 0.0f, 0.0f, 0.0f });
    const size_t block = 256, nblocks = (n + block - 1) / block;
    std::vector<long> block_hits(nblocks, 0);
    const int width = occluder.width();
    auto body = [&] {
        tbb::parallel_for(
            tbb::blocked_range<size_t>(0, nblocks), [&](const tbb::blocked_range<size_t>& r) {
                for (size_t b = r.begin(); b < r.end(); ++b)
                    for (size_t j = b * block; j < std::min(n, (b + 1) * block); ++j) {
                        int hits = 0;
                        occluder.gather(pixels[j] % width, pixels[j] / width, rays, radiance,
                            out.visibility[j], out.bounce[j], hits);
                        block_hits[b] += hits;
                    }
            });
    };
    run_with_threads(nthreads, body);
    out.hits = 0;
    for (long h : block_hits)
        out.hits += h;
}

} // namespace dfx
