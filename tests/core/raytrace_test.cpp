// SPDX-License-Identifier: Apache-2.0
// dfx_raytrace (docs/design.md §4): queries against closed-form geometry, the
// robust origin offset, and Embree's errors reaching the caller as values.
#include <gtest/gtest.h>

#include <cmath>

#include <dfx/raytrace.h>

using namespace dfx;
using Imath::V3f;

namespace {

// The unit square [0,1]² in the plane z = 0, two triangles facing +Z.
struct Square {
    std::vector<float> positions { 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, 0 }; // 4 + padding
    std::vector<uint32_t> indices { 0, 1, 2, 0, 2, 3 };
};

} // namespace

TEST(Raytrace, FirstHitAndAnyHitOnASquare)
{
    // Oracle: a ray from (x, y, 1) straight down meets the square at t = 1 iff
    // 0 ≤ x, y ≤ 1; the barycentrics give the hit point back.
    rt::Device device;
    ASSERT_TRUE(device.ok()) << device.take_errors();
    Square square;
    rt::Scene scene(device);
    scene.add_triangles(7, square.positions, 4, square.indices);
    scene.commit();
    const rt::Hit h = rt::intersect(scene.get(), V3f(0.25f, 0.5f, 1.0f), V3f(0, 0, -1));
    ASSERT_TRUE(h.valid);
    EXPECT_EQ(h.geom, 7u);
    EXPECT_NEAR(h.t, 1.0f, 1e-6f);
    const float* p = square.positions.data();
    const uint32_t* tri = &square.indices[3 * h.prim];
    const float w = 1 - h.u - h.v;
    for (int c = 0; c < 2; ++c) {
        const float x = w * p[3 * tri[0] + c] + h.u * p[3 * tri[1] + c] + h.v * p[3 * tri[2] + c];
        EXPECT_NEAR(x, c == 0 ? 0.25f : 0.5f, 1e-6f);
    }
    EXPECT_FALSE(rt::intersect(scene.get(), V3f(1.5f, 0.5f, 1.0f), V3f(0, 0, -1)).valid);
    EXPECT_TRUE(rt::occluded(scene.get(), V3f(0.5f, 0.5f, 1.0f), V3f(0, 0, -1)));
    EXPECT_FALSE(rt::occluded(scene.get(), V3f(0.5f, 0.5f, 1.0f), V3f(0, 0, -1), 0.5f));
    // An instance reports the instanced geometry's id, at the same distance.
    rt::Scene top(device);
    top.add_instance(scene);
    top.commit();
    const rt::Hit hi = rt::intersect(top.get(), V3f(0.25f, 0.5f, 1.0f), V3f(0, 0, -1));
    ASSERT_TRUE(hi.valid);
    EXPECT_EQ(hi.geom, 7u);
    EXPECT_NEAR(hi.t, 1.0f, 1e-6f);
    EXPECT_TRUE(device.take_errors().empty());
}

TEST(Raytrace, OffsetMovesToTheNormalsSideNearAndFar)
{
    for (float y : { 1e-3f, 0.5f, 100.0f, -100.0f }) {
        const V3f p(0.1f, y, -0.3f), o = rt::offset_ray_origin(p, V3f(0, 1, 0));
        EXPECT_GT(o.y, p.y) << y;
        EXPECT_LT(o.y - p.y, 1e-3f * std::max(1.0f, std::fabs(y))) << y;
    }
}

TEST(Raytrace, EmbreeErrorsComeBackAsMessages)
{
    // A geometry type Embree does not know is refused ("invalid geometry type"): the
    // device's callback keeps the message, and it is taken once.
    rt::Device device;
    ASSERT_TRUE(device.ok());
    RTCGeometry g = rtcNewGeometry(device.get(), RTCGeometryType(12345));
    if (g)
        rtcReleaseGeometry(g);
    const std::string errors = device.take_errors();
    EXPECT_NE(errors.find("Embree: "), std::string::npos) << errors;
    EXPECT_NE(errors.find("invalid geometry type"), std::string::npos) << errors;
    EXPECT_TRUE(device.take_errors().empty());
}
