// SPDX-License-Identifier: Apache-2.0
#include <dfx/raytrace.h>

#include <cmath>
#include <cstring>

namespace dfx::rt {

namespace {

const char*
error_name(RTCError code)
{
    switch (code) {
    case RTC_ERROR_UNKNOWN:
        return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT:
        return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
        return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
        return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
        return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
        return "cancelled";
    default:
        return "error";
    }
}

} // namespace

Device::Device()
{
    m_device = rtcNewDevice(nullptr);
    if (m_device)
        rtcSetDeviceErrorFunction(m_device, &Device::on_error, this);
    else
        m_errors = std::string("Embree: cannot create a device: ")
            + error_name(rtcGetDeviceError(nullptr));
}

Device::~Device()
{
    if (m_device)
        rtcReleaseDevice(m_device);
}

void
Device::on_error(void* user, RTCError code, const char* message)
{
    Device* self = static_cast<Device*>(user);
    std::lock_guard<std::mutex> lock(self->m_mutex);
    if (!self->m_errors.empty())
        self->m_errors += '\n';
    self->m_errors += std::string("Embree: ") + error_name(code)
        + (message ? std::string(": ") + message : "");
}

std::string
Device::take_errors()
{
    std::lock_guard<std::mutex> lock(m_mutex);
    std::string out;
    out.swap(m_errors);
    return out;
}

Scene::Scene(const Device& device, RTCBuildQuality quality, RTCSceneFlags flags)
    : m_device(device.get())
{
    if (!m_device)
        return;
    m_scene = rtcNewScene(m_device);
    if (m_scene) {
        rtcSetSceneFlags(m_scene, flags);
        rtcSetSceneBuildQuality(m_scene, quality);
    }
}

Scene::~Scene()
{
    if (m_scene)
        rtcReleaseScene(m_scene);
}

void
Scene::add_triangles(unsigned id, const std::vector<float>& positions, size_t vertex_count,
    const std::vector<uint32_t>& indices, RTCBuildQuality quality)
{
    if (!m_scene)
        return;
    RTCGeometry g = rtcNewGeometry(m_device, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, positions.data(), 0,
        3 * sizeof(float), vertex_count);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, indices.data(), 0,
        3 * sizeof(uint32_t), indices.size() / 3);
    rtcSetGeometryBuildQuality(g, quality);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(m_scene, g, id);
    rtcReleaseGeometry(g);
}

void
Scene::add_instance(const Scene& child)
{
    if (!m_scene || !child.m_scene)
        return;
    static const float identity[12] = { 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0 };
    RTCGeometry inst = rtcNewGeometry(m_device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, child.m_scene);
    rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity);
    rtcCommitGeometry(inst);
    rtcAttachGeometry(m_scene, inst);
    rtcReleaseGeometry(inst);
}

void
Scene::commit()
{
    if (m_scene)
        rtcCommitScene(m_scene);
}

Hit
intersect(RTCScene scene, const V3f& org, const V3f& dir, float tfar)
{
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh;
    rh.ray.org_x = org.x, rh.ray.org_y = org.y, rh.ray.org_z = org.z;
    rh.ray.dir_x = dir.x, rh.ray.dir_y = dir.y, rh.ray.dir_z = dir.z;
    rh.ray.tnear = 0.0f;
    rh.ray.tfar = tfar;
    rh.ray.time = 0.0f;
    rh.ray.mask = unsigned(-1);
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene, &context, &rh);
    Hit h;
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
        return h;
    h.valid = true;
    h.geom = rh.hit.geomID;
    h.prim = rh.hit.primID;
    h.t = rh.ray.tfar;
    h.u = rh.hit.u;
    h.v = rh.hit.v;
    return h;
}

bool
occluded(RTCScene scene, const V3f& org, const V3f& dir, float tfar)
{
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRay ray;
    ray.org_x = org.x, ray.org_y = org.y, ray.org_z = org.z;
    ray.dir_x = dir.x, ray.dir_y = dir.y, ray.dir_z = dir.z;
    ray.tnear = 0.0f;
    ray.tfar = tfar;
    ray.time = 0.0f;
    ray.mask = unsigned(-1);
    ray.id = 0;
    ray.flags = 0;
    rtcOccluded1(scene, &context, &ray);
    return ray.tfar < 0.0f;
}

V3f
offset_ray_origin(const V3f& p, const V3f& n)
{
    constexpr float origin = 1.0f / 32.0f, float_scale = 1.0f / 65536.0f, int_scale = 256.0f;
    V3f out;
    for (int c = 0; c < 3; ++c) {
        const int offset = int(int_scale * n[c]);
        int32_t bits;
        std::memcpy(&bits, &p[c], sizeof bits);
        bits += (p[c] < 0.0f) ? -offset : offset;
        float moved;
        std::memcpy(&moved, &bits, sizeof moved);
        out[c] = std::fabs(p[c]) < origin ? p[c] + float_scale * n[c] : moved;
    }
    return out;
}

} // namespace dfx::rt
