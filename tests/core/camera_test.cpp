// SPDX-License-Identifier: Apache-2.0
// The thin lens of core/include/dfx/camera.h against its geometry.
#include <cmath>

#include <gtest/gtest.h>

#include <dfx/camera.h>

using namespace dfx;
using Imath::V3d;

namespace {

// Where the lens ray through lens point (lx, ly) that passes through the world
// point X crosses the image: the line from the lens point through X meets the
// plane of focus at F, and every lens ray aimed at F is that pixel's.
void
image_of(const Camera& cam, const ThinLens& lens, const V3d& X, double lx, double ly, double& px,
    double& py)
{
    const V3d axis = apply(cam.world_from_camera, V3d(0, 0, -1));
    const V3d O = apply(cam.world_from_camera, V3d(lx * lens.aperture, ly * lens.aperture, 0));
    const double t = (lens.focus - O.dot(axis)) / (X - O).dot(axis);
    const V3d F = O + t * (X - O);
    ASSERT_TRUE(cam.project(F, px, py));
}

} // namespace

TEST(ThinLens, PinholeWhenTheApertureIsZero)
{
    const Camera cam = make_camera(320, 240, 50.0, nullptr, 10.0, 5.0);
    V3d o, d;
    lens_ray(cam, ThinLens {}, 100.5, 70.25, 0.7, -0.3, o, d);
    const V3d pin = cam.ray_direction(100.5, 70.25);
    EXPECT_EQ(o, V3d(0.0));
    EXPECT_EQ(d, pin);
    EXPECT_EQ(coc_radius_pixels(cam, ThinLens {}, 2.0), 0.0);
}

// Oracle: the lens equation in its image-space form. The rays of one pixel
// meet at depth `focus`; a point nearer or farther is spread over a disc whose
// radius (lens points on the rim) is f_px · A · |1/focus − 1/d|.
TEST(ThinLens, RaysOfAPixelMeetInThePlaneOfFocusAndSpreadAsTheCircleOfConfusion)
{
    const Camera cam = make_camera(640, 480, 40.0, nullptr, -12.0, 3.0);
    const ThinLens lens { 0.01, 1.5 };
    const V3d axis = apply(cam.world_from_camera, V3d(0, 0, -1));
    // Every lens ray of pixel position (200.3, 150.7) passes through the same
    // point at depth 1.5.
    V3d focus_point(0.0);
    for (int k = 0; k < 8; ++k) {
        const double a = 0.785398 * k;
        V3d o, d;
        lens_ray(cam, lens, 200.3, 150.7, std::cos(a), std::sin(a), o, d);
        EXPECT_NEAR(d.length(), 1.0, 1e-12);
        const V3d p = o + d * ((lens.focus - o.dot(axis)) / d.dot(axis));
        if (k == 0)
            focus_point = p;
        EXPECT_NEAR((p - focus_point).length(), 0.0, 1e-12);
    }
    // A point at depth 0.8 and one at 4.0: the images through rim lens points
    // lie on a circle of the closed-form radius around the pinhole image.
    for (const double depth : { 0.8, 4.0 }) {
        const V3d X
            = cam.ray_direction(410.0, 300.0) * (depth / cam.ray_direction(410, 300).dot(axis));
        double cx = 0, cy = 0;
        ASSERT_TRUE(cam.project(X, cx, cy));
        const double expected = coc_radius_pixels(cam, lens, depth);
        EXPECT_NEAR(expected, cam.focal_pixels * 0.01 * std::fabs(1 / 1.5 - 1 / depth), 1e-12);
        for (int k = 0; k < 8; ++k) {
            double px = 0, py = 0;
            image_of(cam, lens, X, std::cos(0.785398 * k), std::sin(0.785398 * k), px, py);
            EXPECT_NEAR(std::hypot(px - cx, py - cy), expected, 2e-3 * expected)
                << "depth " << depth << " lens point " << k;
        }
    }
}

// Windows (docs/design.md §1): an overscan plate's camera is the display
// window's. Oracle: the 64x48 camera without windows, at the same display
// position (buffer position + the data window's offset).
TEST(Camera, OverscanSeesTheDisplayWindowsLens)
{
    OIIO::ImageSpec overscan(72, 56, 3, OIIO::TypeFloat);
    overscan.x = overscan.y = -4;
    overscan.full_x = overscan.full_y = 0;
    overscan.full_width = 64, overscan.full_height = 48;
    const Camera cam = make_camera(overscan, 40.0, 5.0, -3.0);
    const Camera full = make_camera(64, 48, 40.0, nullptr, 5.0, -3.0);
    EXPECT_EQ(cam.width, 72);
    EXPECT_EQ(cam.full_width, 64);
    EXPECT_NEAR(cam.focal_pixels, 32.0 / std::tan(20.0 * M_PI / 180.0), 1e-9);
    for (double bx : { 0.5, 4.5, 40.0, 71.5 })
        for (double by : { 0.5, 30.25, 55.5 }) {
            const V3d a = cam.ray_direction(bx, by), b = full.ray_direction(bx - 4, by - 4);
            EXPECT_NEAR((a - b).length(), 0.0, 1e-12) << bx << "," << by;
            double px = 0, py = 0;
            ASSERT_TRUE(cam.project(3.0 * a, px, py));
            EXPECT_NEAR(px, bx, 1e-9);
            EXPECT_NEAR(py, by, 1e-9);
            const V3d p = cam.point_at_depth(bx, by, 2.0);
            EXPECT_NEAR(p.dot(apply(cam.world_from_camera, V3d(0, 0, -1))), 2.0, 1e-12);
        }
    EXPECT_DOUBLE_EQ(cam.buffer_x(0.0), 4.0);
    EXPECT_DOUBLE_EQ(cam.buffer_y(10.0), 14.0);
    // A crop (data window inside the display window) the other way round.
    OIIO::ImageSpec crop(20, 10, 3, OIIO::TypeFloat);
    crop.x = 30, crop.y = 12;
    crop.full_width = 64, crop.full_height = 48;
    const Camera cropped = make_camera(crop, 40.0, 5.0, -3.0);
    EXPECT_NEAR(
        (cropped.ray_direction(0.5, 0.5) - full.ray_direction(30.5, 12.5)).length(), 0.0, 1e-12);
}
