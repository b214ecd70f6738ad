// SPDX-License-Identifier: Apache-2.0
// What the operators that ray trace share (Embree 3; library dfx_raytrace,
// docs/design.md §4): a device whose errors come back as values, scenes of
// triangle meshes and instances that release themselves, first-hit and any-hit
// queries, and the robust offset of a ray's origin off a surface.
#pragma once

#include <cstdint>
#include <limits>
#include <mutex>
#include <string>
#include <vector>

#include <embree3/rtcore.h>
#include <Imath/ImathVec.h>

namespace dfx::rt {

using Imath::V3f;

constexpr float k_ray_inf = std::numeric_limits<float>::infinity();

/// An Embree device. Embree reports errors through a callback; they are kept
/// here and returned by take_errors() ("Embree: <code>: <message>"), so a
/// failed allocation or an invalid argument reaches the user as a message.
class Device {
public:
    Device();
    ~Device();
    Device(const Device&) = delete;
    Device& operator=(const Device&) = delete;
    RTCDevice get() const { return m_device; }
    bool ok() const { return m_device != nullptr; }
    /// The errors reported since the last call (empty: none), one per line.
    std::string take_errors();

private:
    static void on_error(void* user, RTCError code, const char* message);
    RTCDevice m_device = nullptr;
    std::mutex m_mutex;
    std::string m_errors;
};

/// An Embree scene (robust intersection by default), released with it.
class Scene {
public:
    explicit Scene(const Device& device, RTCBuildQuality quality = RTC_BUILD_QUALITY_MEDIUM,
        RTCSceneFlags flags = RTC_SCENE_FLAG_ROBUST);
    ~Scene();
    Scene(const Scene&) = delete;
    Scene& operator=(const Scene&) = delete;
    RTCScene get() const { return m_scene; }
    /// Attach a triangle mesh under geometry id `id`, sharing the caller's
    /// buffers: `positions` xyz with one vertex of padding (Embree reads 16
    /// bytes per vertex), `vertex_count` vertices, `indices` 3 per triangle.
    /// The buffers must outlive the scene.
    void add_triangles(unsigned id, const std::vector<float>& positions, size_t vertex_count,
        const std::vector<uint32_t>& indices, RTCBuildQuality quality = RTC_BUILD_QUALITY_HIGH);
    /// Attach `child` as an instance with the identity transform (its BVH is
    /// shared, not rebuilt); a hit reports the child's geometry id.
    void add_instance(const Scene& child);
    void commit();

private:
    RTCDevice m_device = nullptr;
    RTCScene m_scene = nullptr;
};

/// A first hit: the geometry and primitive (triangle) ids, the distance t
/// along the ray and Embree's barycentric (u, v): p = (1−u−v)p0 + u p1 + v p2.
struct Hit {
    bool valid = false;
    unsigned geom = 0, prim = 0;
    float t = 0, u = 0, v = 0;
};

/// The first hit of the ray org + t·dir, 0 ≤ t ≤ tfar.
Hit intersect(RTCScene scene, const V3f& org, const V3f& dir, float tfar = k_ray_inf);
/// Whether anything lies on the ray within 0 ≤ t ≤ tfar.
bool occluded(RTCScene scene, const V3f& org, const V3f& dir, float tfar = k_ray_inf);

/// Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection"
/// (Ray Tracing Gems, ch. 6): move `p` off the surface along the geometric
/// normal `n` (pointing to the side the new ray leaves from) by a few ULPs,
/// or by a fixed epsilon near the origin where ULPs are tiny.
V3f offset_ray_origin(const V3f& p, const V3f& n);

} // namespace dfx::rt
