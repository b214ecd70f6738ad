// SPDX-License-Identifier: Apache-2.0
// The sky a proxy pixel sees and the light the rest of the proxy sends it
// (library dfx_raytrace; docs/design.md §6.6). Shared by MaterialStrokeSolve
// (the sky term of eq. 1) and the renderer's re-render of the proxy.
//
// The proxy (PROXY layout: unit normal N, position P, coverage A per pixel) is
// turned into a triangle mesh through its pixel centres: a 2×2 block of covered
// pixels makes two triangles unless its depths |P| differ by more than the factor
// 1 + max_depth_jump (a silhouette over a far background is not a surface). For a
// pixel at P with normal n, `rays` cosine-weighted directions (a Hammersley set
// rotated per pixel by a counter-based hash: stratified and deterministic) are traced
// against that mesh; the ones that leave it see the sky:
//
//   V_p = (rays that escape) / rays          (cosine-weighted open-sky fraction, C_p = π·V_p)
//   R_p = π · (Σ over rays that hit the proxy at q of radiance(q)) / rays
//
// R_p estimates ∫ L_q (n·ω) dω over the directions that meet the proxy: the
// irradiance the proxy's own surfaces send to p (radiance(q) interpolated from the
// three pixels of the triangle hit). With radiance = the photo, a Lambertian proxy
// sends towards p what it sends to the camera, so R_p holds every bounce.
// Only what the camera sees is in the mesh: surfaces outside the frame or hidden
// behind others count as open sky.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace dfx {

struct SkyVisibilityOptions {
    int rays = 64; ///< cosine-weighted rays per pixel
    uint64_t seed = 0x5eed; ///< the per-pixel rotation of the Hammersley set
    float max_depth_jump = 0.25f; ///< a block is not a surface when max |P| > (1 + this)·min |P|
};

/// The PROXY pixels as float arrays (row-major, width·height entries):
/// normal and position 3 floats per pixel, coverage 1.
struct ProxyPixels {
    int width = 0, height = 0;
    std::vector<float> normal, position, coverage;
    bool covered(int x, int y) const { return coverage[size_t(y) * width + x] > 0.0f; }
};

/// The proxy mesh and its Embree scene (opaque; built once, traced many times).
class ProxyOccluder {
public:
    ProxyOccluder();
    ~ProxyOccluder();
    ProxyOccluder(const ProxyOccluder&) = delete;
    ProxyOccluder& operator=(const ProxyOccluder&) = delete;
    /// Build from the proxy. False with `error` set when Embree fails.
    bool build(const ProxyPixels& proxy, const SkyVisibilityOptions& options, std::string& error);
    /// Number of triangles in the mesh.
    size_t triangles() const;
    /// The proxy's width (pixel index = y·width + x).
    int width() const;
    /// V and R at pixel (x, y) of the proxy (see above). `radiance` (3 floats a pixel,
    /// may be null: R = 0) is read at the pixels of the triangles hit. `hits` counts
    /// the rays that met the proxy. A pixel without coverage gets V = 1, R = 0.
    void gather(int x, int y, int rays, const float* radiance, float& visibility,
        std::array<float, 3>& bounce, int& hits) const;

private:
    struct Impl;
    Impl* m_impl = nullptr;
};

/// Per-pixel V and R for a list of pixels (`pixels` as y·width + x), in parallel
/// over fixed blocks (bit-identical for any thread count). `any_hit` tells whether
/// any ray met the proxy (the proxy is more than one convex surface).
struct SkyVisibilityResult {
    std::vector<float> visibility;
    std::vector<std::array<float, 3>> bounce;
    long hits = 0;
};
void gather_sky_visibility(const ProxyOccluder& occluder, const std::vector<int>& pixels, int rays,
    const float* radiance, SkyVisibilityResult& out, int nthreads = 0);

} // namespace dfx
