// SPDX-License-Identifier: Apache-2.0
// ProxyMask and ProxyMerge (plugins/proxymerge/README.md). Oracles: the
// closed-form nearest hit of a sphere in front of a plane along each pixel's
// ray (written here, independent of ProxyGeometry's intersection code), the
// union of coverages where one silhouette crosses a pixel, and the mask's
// product by definition.
#include <cmath>

#include <gtest/gtest.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "proxy_geometry.h"
#include "proxy_merge.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace {

constexpr int W = 160, H = 120;

ImageBuf
photo()
{
    ImageBuf p(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(p);
    return p;
}

dfx::ProxyResult
make(std::initializer_list<std::pair<const char*, const char*>> values)
{
    static dfx::ProxyGeometryOp op;
    dfx::Params p(&op.decl());
    for (const auto& [k, v] : values) {
        std::string why;
        EXPECT_TRUE(p.set(k, v, &why)) << why;
    }
    dfx::ProxySettings settings;
    std::string why;
    EXPECT_TRUE(dfx::proxy_params().parse(p, settings, &why)) << why;
    dfx::ProxyResult r = dfx::proxy_geometry(photo(), settings);
    EXPECT_FALSE(r.has_error()) << r.geterror();
    return r;
}

struct Px {
    V3d n, p;
    float a = 0;
};

Px
at(const ImageBuf& img, int x, int y)
{
    float v[7];
    img.getpixel(x, y, v, 7);
    return { V3d(v[0], v[1], v[2]), V3d(v[3], v[4], v[5]), v[6] };
}

/// The sphere's first hit along the unit ray d from the origin (closed form).
bool
sphere_hit(const V3d& c, double r, const V3d& d, V3d& p)
{
    const double b = d.dot(c), disc = b * b - (c.dot(c) - r * r);
    if (disc < 0)
        return false;
    const double t = b - std::sqrt(disc);
    if (t <= 0)
        return false;
    p = d * t;
    return true;
}

} // namespace

TEST(ProxyMerge, TheNearerSurfaceGivesNormalAndPositionAndCoverageIsTheUnion)
{
    const auto sphere = make({ { "shape", "sphere" }, { "hfov", "40" }, { "center", "70,55" },
        { "radius", "30" }, { "depth", "0.3" } });
    const auto plane
        = make({ { "shape", "plane" }, { "hfov", "40" }, { "depth", "0.6" }, { "tilt", "20" } });
    for (int order = 0; order < 2; ++order) {
        const dfx::ProxyMergeResult m = order == 0 ? dfx::proxy_merge(sphere.proxy, plane.proxy)
                                                   : dfx::proxy_merge(plane.proxy, sphere.proxy);
        ASSERT_FALSE(m.has_error()) << m.geterror();
        long inside = 0, rim = 0;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const Px s = at(sphere.proxy, x, y), b = at(plane.proxy, x, y),
                         o = at(m.proxy, x, y);
                ASSERT_EQ(b.a, 1.0f); // the plane fills the frame
                // The union: the plane covers the pixel wholly.
                EXPECT_EQ(o.a, 1.0f) << x << "," << y;
                const V3d d = b.p.normalized(); // the pixel-centre ray
                V3d hit;
                const bool on_sphere = sphere_hit(sphere.shape.point, sphere.shape.radius, d, hit);
                if (s.a == 1.0f) {
                    ++inside;
                    ASSERT_TRUE(on_sphere) << x << "," << y;
                    EXPECT_LT((o.p - hit).length(), 1e-6) << x << "," << y;
                    EXPECT_LT((o.n - (hit - sphere.shape.point).normalized()).length(), 1e-5);
                } else if (s.a == 0.0f) {
                    EXPECT_EQ(o.p, b.p);
                    EXPECT_EQ(o.n, b.n);
                } else {
                    ++rim; // the sphere's silhouette over the plane
                    EXPECT_EQ(o.p, s.a >= 0.5f ? s.p : b.p) << x << "," << y << " A " << s.a;
                }
            }
        EXPECT_GT(inside, 2000);
        EXPECT_GT(rim, 100);
        const std::string desc = m.proxy.spec().get_string_attribute("dfx:proxy");
        const std::string first
            = (order == 0 ? sphere : plane).proxy.spec().get_string_attribute("dfx:proxy");
        EXPECT_EQ(desc.rfind(first + " + ", 0), 0u) << desc;
    }
}

TEST(ProxyMerge, DisjointShapesKeepTheirOwnPixelsAndCoverage)
{
    const auto left = make(
        { { "shape", "sphere" }, { "hfov", "40" }, { "center", "40,60" }, { "radius", "25" } });
    const auto right = make(
        { { "shape", "sphere" }, { "hfov", "40" }, { "center", "120,60" }, { "radius", "25" } });
    const dfx::ProxyMergeResult m = dfx::proxy_merge(left.proxy, right.proxy);
    ASSERT_FALSE(m.has_error()) << m.geterror();
    long covered = 0, second = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const Px l = at(left.proxy, x, y), r = at(right.proxy, x, y), o = at(m.proxy, x, y);
            ASSERT_FALSE(l.a > 0 && r.a > 0);
            const Px& e = l.a > 0 ? l : r;
            EXPECT_EQ(o.a, e.a);
            EXPECT_EQ(o.p, e.p);
            EXPECT_EQ(o.n, e.n);
            covered += o.a > 0;
            second += r.a > 0;
        }
    EXPECT_EQ(m.covered, covered);
    EXPECT_EQ(m.from_second, second);
}

TEST(ProxyMerge, MetadataOfTheFirstWinsAndTheSecondsOthersAreKept)
{
    auto a = make({ { "shape", "sphere" }, { "hfov", "40" }, { "radius", "25" } });
    auto b = make({ { "shape", "plane" }, { "hfov", "40" }, { "depth", "0.6" } });
    a.proxy.specmod().attribute("dfx:focus_distance", 0.25f);
    b.proxy.specmod().attribute("dfx:focus_distance", 0.5f);
    b.proxy.specmod().attribute("dfx:sundir", "0,1,0");
    const dfx::ProxyMergeResult m = dfx::proxy_merge(a.proxy, b.proxy);
    ASSERT_FALSE(m.has_error()) << m.geterror();
    EXPECT_EQ(m.proxy.spec().get_float_attribute("dfx:focus_distance"), 0.25f);
    EXPECT_EQ(m.proxy.spec().get_string_attribute("dfx:sundir"), "0,1,0");
    EXPECT_EQ(m.proxy.spec().get_float_attribute("dfx:hfov"), 40.0f);
}

TEST(ProxyMerge, ProxiesOfDifferentCamerasOrSizesAreRefused)
{
    const auto a = make({ { "shape", "sphere" }, { "hfov", "40" }, { "radius", "25" } });
    const auto b = make({ { "shape", "plane" }, { "hfov", "41" } });
    dfx::ProxyMergeResult m = dfx::proxy_merge(a.proxy, b.proxy);
    ASSERT_TRUE(m.has_error());
    EXPECT_NE(m.geterror().find("different cameras (hfov 40 / 41"), std::string::npos);

    const auto c = make({ { "shape", "plane" }, { "hfov", "40" }, { "pitch", "10" } });
    m = dfx::proxy_merge(a.proxy, c.proxy);
    ASSERT_TRUE(m.has_error());
    EXPECT_NE(m.geterror().find("pitch 0 / 10"), std::string::npos);

    ImageBuf small;
    small.copy(a.proxy);
    small = OIIO::ImageBufAlgo::cut(small, OIIO::ROI(0, 80, 0, 60));
    m = dfx::proxy_merge(a.proxy, small);
    ASSERT_TRUE(m.has_error());
    EXPECT_NE(m.geterror().find("make both on one photo"), std::string::npos) << m.geterror();

    ImageBuf rgb(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    m = dfx::proxy_merge(a.proxy, rgb);
    ASSERT_TRUE(m.has_error());
    EXPECT_NE(m.geterror().find("the second proxy has no channel 'N.X'"), std::string::npos)
        << m.geterror();

    ImageBuf nan;
    nan.copy(a.proxy);
    const float bad[7] = { 0, 0, 1, 0, 0, NAN, 1 };
    nan.setpixel(3, 4, bad, 7);
    m = dfx::proxy_merge(nan, a.proxy);
    ASSERT_TRUE(m.has_error());
    EXPECT_NE(m.geterror().find("non-finite P.Z at pixel (3, 4)"), std::string::npos)
        << m.geterror();
}

TEST(ProxyMask, CoverageIsTheProductAndUncoveredPixelsAreEmpty)
{
    const auto plane = make({ { "shape", "plane" }, { "hfov", "40" }, { "depth", "0.6" } });
    ImageBuf mask(OIIO::ImageSpec(W, H, 1, OIIO::TypeFloat));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float v = x < 60 ? 1.0f : (x == 60 ? 0.25f : (x == 61 ? 2.0f : -1.0f));
            mask.setpixel(x, y, &v, 1);
        }
    const dfx::ProxyMergeResult m = dfx::proxy_mask(plane.proxy, mask);
    ASSERT_FALSE(m.has_error()) << m.geterror();
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const Px p = at(plane.proxy, x, y), o = at(m.proxy, x, y);
            const float want = x < 60 ? 1.0f : (x == 60 ? 0.25f : (x == 61 ? 1.0f : 0.0f));
            EXPECT_EQ(o.a, want) << x;
            EXPECT_EQ(o.p, want > 0 ? p.p : V3d(0));
            EXPECT_EQ(o.n, want > 0 ? p.n : V3d(0));
        }
    EXPECT_EQ(m.covered, long(62) * H);
    EXPECT_EQ(m.proxy.spec().get_string_attribute("dfx:proxy"),
        plane.proxy.spec().get_string_attribute("dfx:proxy"));

    ImageBuf other(OIIO::ImageSpec(W / 2, H, 1, OIIO::TypeFloat));
    const dfx::ProxyMergeResult bad = dfx::proxy_mask(plane.proxy, other);
    ASSERT_TRUE(bad.has_error());
    EXPECT_NE(bad.geterror().find("the mask (second input) is 80x120"), std::string::npos);

    ImageBuf black(OIIO::ImageSpec(W, H, 1, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(black);
    const dfx::ProxyMergeResult none = dfx::proxy_mask(plane.proxy, black);
    ASSERT_FALSE(none.has_error());
    ASSERT_EQ(none.warnings().size(), 1u);
    EXPECT_NE(none.warnings()[0].find("leaves no pixel"), std::string::npos);
}
