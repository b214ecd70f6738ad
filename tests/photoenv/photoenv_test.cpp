// SPDX-License-Identifier: Apache-2.0
// PhotoEnv (plugins/photoenv/README.md). Oracles: a constant photo gives a
// constant panorama (the push-pull fill of a constant is that constant); a
// photo whose pixels hold their own ray direction gives, inside the frame,
// each texel its own direction, with the lat-long convention and the pose's
// yaw written out here (docs/design.md §1); the frame's solid angle in closed
// form, 4·asin(sin a·sin b) for a frustum of half-angles a, b; and the fill
// meets itself across the seam and behind the camera.
#include <array>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <dfx/backplate.h>
#include <dfx/camera.h>

#include "photo_env.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace {

constexpr int W = 160, H = 120;
constexpr double k_pi = 3.14159265358979323846;

ImageBuf
proxy_of(double hfov, double pitch, double roll, double yaw_degrees = 0)
{
    OIIO::ImageSpec spec(W, H, 7, OIIO::TypeFloat);
    spec.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    dfx::set_camera_metadata(spec, hfov, pitch, roll);
    if (yaw_degrees != 0) {
        dfx::CameraPose pose;
        pose.yaw_degrees = yaw_degrees, pose.pitch_degrees = pitch, pose.roll_degrees = roll;
        dfx::set_pose_metadata(spec, dfx::world_from_camera(pose));
    }
    ImageBuf proxy(spec);
    OIIO::ImageBufAlgo::zero(proxy);
    return proxy;
}

/// The lat-long convention, restated: row 0 is +Y, the centre +Z, s = 0.25 is +X.
V3d
texel_direction(int i, int j, int width)
{
    const double s = (j + 0.5) / width, t = (i + 0.5) / (width / 2);
    const double phi = 2 * k_pi * (s - 0.5), lat = k_pi * (0.5 - t);
    return V3d(-std::cos(lat) * std::sin(phi), std::sin(lat), std::cos(lat) * std::cos(phi));
}

std::array<float, 3>
texel(const ImageBuf& pano, int i, int j)
{
    std::array<float, 3> v {};
    pano.getpixel(j, i, v.data(), 3);
    return v;
}

} // namespace

TEST(PhotoEnv, ConstantPhotoGivesAConstantPanorama)
{
    ImageBuf photo(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    const float K[3] = { 0.2f, 0.5f, 0.1f };
    OIIO::ImageBufAlgo::fill(photo, K);
    const dfx::PhotoEnvResult r = dfx::photo_env(photo, proxy_of(40, 0, 0));
    ASSERT_FALSE(r.has_error()) << r.geterror();
    ASSERT_EQ(r.panorama.spec().width, 1024);
    ASSERT_EQ(r.panorama.spec().height, 512);
    const auto stats = OIIO::ImageBufAlgo::computePixelStats(r.panorama);
    for (int c = 0; c < 3; ++c) {
        EXPECT_NEAR(stats.min[size_t(c)], K[c], 1e-5 * K[c]) << "channel " << c;
        EXPECT_NEAR(stats.max[size_t(c)], K[c], 1e-5 * K[c]) << "channel " << c;
    }
    // The frame's solid angle, its edges moved in by half the backplate's fade
    // border (the weight's ramp integrates to half its width).
    const double f = (W / 2.0) / std::tan(20.0 * k_pi / 180.0);
    const double inset = 0.5 * dfx::Backplate::border * H;
    const double a = std::atan((W / 2.0 - inset) / f), b = std::atan((H / 2.0 - inset) / f);
    const double expected = 4 * std::asin(std::sin(a) * std::sin(b)) / (4 * k_pi);
    EXPECT_NEAR(r.frame_fraction, expected, 0.03 * expected);
    std::printf("frame fraction %.5f, closed form %.5f\n", r.frame_fraction, expected);
}

// Pitch, roll and a scene yaw: the texel at scene direction d sees the photo
// at the pixel of R_y(−yaw)·d (DropletFX's world), whose value is that
// direction coded as 0.5 + 0.5·d.
TEST(PhotoEnv, EachTexelSeesItsOwnDirection)
{
    const double hfov = 40, pitch = 10, roll = 5, yaw = 30;
    const dfx::Camera cam = dfx::make_camera(W, H, hfov, nullptr, pitch, roll);
    ImageBuf photo(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const V3d d = cam.ray_direction(x + 0.5, y + 0.5);
            const float v[3]
                = { float(0.5 + 0.5 * d.x), float(0.5 + 0.5 * d.y), float(0.5 + 0.5 * d.z) };
            photo.setpixel(x, y, v, 3);
        }
    const dfx::PhotoEnvResult r = dfx::photo_env(photo, proxy_of(hfov, pitch, roll, yaw));
    ASSERT_FALSE(r.has_error()) << r.geterror();
    const int PW = r.panorama.spec().width, PH = r.panorama.spec().height;
    const double c = std::cos(yaw * k_pi / 180), s = std::sin(yaw * k_pi / 180);
    int checked = 0;
    double worst = 0;
    for (int i = 0; i < PH; ++i)
        for (int j = 0; j < PW; ++j) {
            const V3d d = texel_direction(i, j, PW);
            const V3d e(c * d.x - s * d.z, d.y, s * d.x + c * d.z); // R_y(−yaw)·d
            double px, py;
            if (!cam.project(e, px, py))
                continue;
            // Well inside the frame: away from the fade border and the edge texels.
            if (std::min({ px, py, W - px, H - py }) < 0.15 * H)
                continue;
            const auto v = texel(r.panorama, i, j);
            for (int k = 0; k < 3; ++k)
                worst = std::max(worst, std::abs(v[size_t(k)] - (0.5 + 0.5 * e[k])));
            ++checked;
        }
    std::printf("%d texels inside the frame, worst |error| %.2e\n", checked, worst);
    EXPECT_GT(checked, 1000);
    EXPECT_LT(worst, 3e-3);
}

// A photo red on its left and green on its right: the fill is smooth where the
// panorama's columns wrap (the seam, −Z, in the photo's rows) and behind the
// camera (+Z, the middle column), where a fill that does not wrap would join
// the colours of the frame's two sides.
TEST(PhotoEnv, TheFillWrapsAround)
{
    ImageBuf photo(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    const float red[3] = { 0.8f, 0.05f, 0.05f }, green[3] = { 0.05f, 0.8f, 0.05f };
    OIIO::ImageBufAlgo::fill(photo, red, OIIO::ROI(0, W / 2, 0, H, 0, 1, 0, 3));
    OIIO::ImageBufAlgo::fill(photo, green, OIIO::ROI(W / 2, W, 0, H, 0, 1, 0, 3));
    dfx::PhotoEnvSettings o;
    o.width = 512;
    const dfx::PhotoEnvResult r = dfx::photo_env(photo, proxy_of(40, 0, 0), o);
    ASSERT_FALSE(r.has_error()) << r.geterror();
    const int PW = 512, PH = 256;
    double seam = 0, behind = 0, neighbours = 0;
    for (int i = 0; i < PH; ++i) {
        for (int pair = 0; pair < 3; ++pair) {
            const int j0 = pair == 0 ? PW - 1 : pair == 1 ? PW / 2 - 1 : PW / 4;
            const int j1 = (j0 + 1) % PW;
            const auto a = texel(r.panorama, i, j0), b = texel(r.panorama, i, j1);
            double d = 0;
            for (int k = 0; k < 3; ++k)
                d = std::max(d, double(std::abs(a[size_t(k)] - b[size_t(k)])));
            double& slot = pair == 0 ? seam : pair == 1 ? behind : neighbours;
            slot = std::max(slot, d);
        }
    }
    std::printf("largest step between columns: behind the camera %.4f, a quarter turn %.4f, "
                "across the seam (in the frame's rows too) %.4f\n",
        behind, neighbours, seam);
    EXPECT_LT(behind, 0.02);
    EXPECT_LT(neighbours, 0.02);
    // The seam runs through the photo's middle, where red meets green in the photo
    // itself: at most the photo's own step.
    EXPECT_LT(seam, 0.8);
    // The left of the photo (−X side) is red, the right green: −X is s = 0.75.
    const auto left = texel(r.panorama, PH / 2, PW / 2 + PW / 4 - 2);
    const auto right = texel(r.panorama, PH / 2, PW / 4 + 2);
    EXPECT_GT(left[0], left[1]);
    EXPECT_GT(right[1], right[0]);
}

TEST(PhotoEnv, BadInput)
{
    ImageBuf photo(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(photo);
    {
        ImageBuf bare(OIIO::ImageSpec(W, H, 7, OIIO::TypeFloat));
        const auto r = dfx::photo_env(photo, bare);
        EXPECT_TRUE(r.has_error());
        EXPECT_NE(r.geterror().find("no camera metadata (dfx:hfov"), std::string::npos)
            << r.geterror();
    }
    {
        ImageBuf small(OIIO::ImageSpec(W / 2, H, 3, OIIO::TypeFloat));
        OIIO::ImageBufAlgo::zero(small);
        const auto r = dfx::photo_env(small, proxy_of(40, 0, 0));
        EXPECT_TRUE(r.has_error());
        EXPECT_NE(r.geterror().find("but the photo is 80x120+0+0 (display 80x120+0+0)"),
            std::string::npos)
            << r.geterror();
    }
    {
        dfx::PhotoEnvSettings o;
        o.width = 513;
        const auto r = dfx::photo_env(photo, proxy_of(40, 0, 0), o);
        EXPECT_TRUE(r.has_error());
        EXPECT_NE(r.geterror().find("width=513 must be even"), std::string::npos) << r.geterror();
    }
    {
        ImageBuf grey(OIIO::ImageSpec(W, H, 1, OIIO::TypeFloat));
        OIIO::ImageBufAlgo::zero(grey);
        const auto r = dfx::photo_env(grey, proxy_of(40, 0, 0));
        EXPECT_TRUE(r.has_error());
        EXPECT_NE(r.geterror().find("3 colour channels (it has 1)"), std::string::npos)
            << r.geterror();
    }
}
