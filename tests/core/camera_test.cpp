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
