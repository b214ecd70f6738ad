// SPDX-License-Identifier: Apache-2.0
// DofEstimate against synthetic ground truth (issue 12): a sharp textured
// photo of a tilted plane, blurred by the thin-lens model itself — a gather
// blur whose kernel at each pixel is the uniform disc of radius
// coc_radius_pixels(camera, lens, depth) (core/include/dfx/camera.h), each
// neighbour weighted by the area of its pixel inside the disc — must give back
// the lens: aperture within 10 %, focus depth within 5 % (the issue's
// tolerances).
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include <dfx/camera.h>

#include "dof_estimate.h"
#include "proxy_fixtures.h"

using OIIO::ImageBuf;

namespace {

constexpr int k_w = 384, k_h = 256;

// A plane whose depth runs from ~4 m (top row) to ~1.2 m (bottom row).
ImageBuf
tilted_plane_proxy()
{
    const Imath::V3d normal = Imath::V3d(0, 2.215, 1).normalized();
    return fixtures::make_proxy(k_w, k_h, fixtures::plane(Imath::V3d(0, 0, -1.846), normal));
}

// Deterministic grey level of a cell, in [0.1, 0.9].
double
cell_grey(int i, int j)
{
    uint32_t hsh = uint32_t(i * 73856093) ^ uint32_t(j * 19349663);
    hsh ^= hsh >> 13, hsh *= 0x5bd1e995u, hsh ^= hsh >> 15;
    return 0.1 + 0.8 * double(hsh % 1000) / 999.0;
}

// The sharp photo: a checker of 28-pixel cells turned by 20°, random grey per
// cell, each pixel the mean of 4×4 samples (sub-pixel edges of every phase).
std::vector<float>
sharp_texture()
{
    std::vector<float> img(size_t(k_w) * k_h);
    const double c = std::cos(0.35), s = std::sin(0.35), cell = 28;
    for (int y = 0; y < k_h; ++y)
        for (int x = 0; x < k_w; ++x) {
            double acc = 0;
            for (int sy = 0; sy < 4; ++sy)
                for (int sx = 0; sx < 4; ++sx) {
                    const double px = x + (sx + 0.5) / 4, py = y + (sy + 0.5) / 4;
                    const double u = c * px + s * py, v = -s * px + c * py;
                    acc += cell_grey(int(std::floor(u / cell)), int(std::floor(v / cell)));
                }
            img[size_t(y) * k_w + x] = float(acc / 16);
        }
    return img;
}

// The disc of radius r as weights on the pixel grid: the area of each pixel
// inside the disc (8×8 samples), normalised; r < ½ leaves the pixel alone.
const std::vector<double>&
disc_kernel(int key, int& radius)
{
    static std::map<int, std::vector<double>> cache;
    const double r = key * 0.05;
    radius = int(std::ceil(r + 0.5));
    auto it = cache.find(key);
    if (it != cache.end())
        return it->second;
    const int n = 2 * radius + 1;
    std::vector<double> k(size_t(n) * n, 0.0);
    double sum = 0;
    for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) {
            double a = 0;
            for (int sy = 0; sy < 8; ++sy)
                for (int sx = 0; sx < 8; ++sx) {
                    const double x = dx - 0.5 + (sx + 0.5) / 8, y = dy - 0.5 + (sy + 0.5) / 8;
                    a += x * x + y * y <= r * r ? 1 : 0;
                }
            sum += k[size_t(dy + radius) * n + dx + radius] = a;
        }
    if (sum == 0)
        k[size_t(radius) * n + radius] = sum = 1;
    for (double& v : k)
        v /= sum;
    return cache.emplace(key, std::move(k)).first->second;
}

// The photo of the plane through the thin lens (gather blur), RGB.
ImageBuf
thin_lens_photo(const ImageBuf& proxy, const dfx::ThinLens& lens)
{
    const dfx::Camera cam = dfx::make_camera(k_w, k_h, fixtures::k_hfov, nullptr, 0, 0);
    const std::vector<float> sharp = sharp_texture();
    OIIO::ImageSpec spec(k_w, k_h, 3, OIIO::TypeFloat);
    ImageBuf photo(spec);
    for (int y = 0; y < k_h; ++y)
        for (int x = 0; x < k_w; ++x) {
            float p[7];
            proxy.getpixel(x, y, p, 7);
            const double depth = -p[5]; // camera = world here (no pitch, no roll)
            const double r = dfx::coc_radius_pixels(cam, lens, depth);
            int radius = 0;
            const std::vector<double>& k = disc_kernel(int(std::lround(r / 0.05)), radius);
            const int n = 2 * radius + 1;
            double acc = 0;
            for (int dy = -radius; dy <= radius; ++dy)
                for (int dx = -radius; dx <= radius; ++dx) {
                    const int sx = std::clamp(x + dx, 0, k_w - 1),
                              sy = std::clamp(y + dy, 0, k_h - 1);
                    acc += k[size_t(dy + radius) * n + dx + radius] * sharp[size_t(sy) * k_w + sx];
                }
            const float v[3] = { float(acc), float(acc), float(acc) };
            photo.setpixel(x, y, v, 3);
        }
    return photo;
}

void
expect_recovers(const dfx::ThinLens& lens, const char* what)
{
    const ImageBuf proxy = tilted_plane_proxy();
    const ImageBuf photo = thin_lens_photo(proxy, lens);
    const dfx::DofEstimateResult res = dfx::dof_estimate(photo, proxy);
    ASSERT_FALSE(res.has_error()) << res.geterror();
    for (const std::string& line : res.infos())
        std::printf("  %s: %s\n", what, line.c_str());
    for (const std::string& line : res.warnings())
        std::printf("  %s warning: %s\n", what, line.c_str());
    ASSERT_TRUE(res.fit.valid) << what;
    EXPECT_FALSE(res.fit.sharp);
    const double ea = res.fit.aperture / lens.aperture - 1, ef = res.fit.focus / lens.focus - 1;
    std::printf("  %s: aperture %.5f m (true %.5f, %+.1f %%), focus %.4f m (true %.4f, %+.1f %%)\n",
        what, res.fit.aperture, lens.aperture, 100 * ea, res.fit.focus, lens.focus, 100 * ef);
    EXPECT_LT(std::abs(ea), 0.10) << what;
    EXPECT_LT(std::abs(ef), 0.05) << what;
    float f = 0, a = 0;
    ASSERT_TRUE(res.proxy.spec().getattribute("dfx:focus_distance", OIIO::TypeFloat, &f));
    ASSERT_TRUE(res.proxy.spec().getattribute("dfx:lens_aperture", OIIO::TypeFloat, &a));
    EXPECT_FLOAT_EQ(f, float(res.fit.focus));
    EXPECT_FLOAT_EQ(a, float(res.fit.aperture));
}

} // namespace

// Oracle: the thin lens that blurred the photo (focus inside the depth range,
// circles of confusion up to 6 px at the near end, 4.5 px at the far end).
TEST(DofEstimate, RecoversFocusInsideTheRange)
{
    expect_recovers({ 0.034, 2.0 }, "focus 2 m, A 34 mm");
}

// Oracle: a second lens, focused far (3 m) with a smaller aperture, so the far
// part is nearly sharp and the blur grows towards the camera (5.3 px).
TEST(DofEstimate, RecoversAFarFocusAndSmallerAperture)
{
    expect_recovers({ 0.02, 3.0 }, "focus 3 m, A 20 mm");
}

// Oracle: a pinhole photo (no blur) is sharp at every depth: aperture 0.
TEST(DofEstimate, SharpPhotoHasNoAperture)
{
    const ImageBuf proxy = tilted_plane_proxy();
    const ImageBuf photo = thin_lens_photo(proxy, { 0.0, 2.0 });
    const dfx::DofEstimateResult res = dfx::dof_estimate(photo, proxy);
    ASSERT_FALSE(res.has_error()) << res.geterror();
    ASSERT_TRUE(res.fit.valid);
    EXPECT_TRUE(res.fit.sharp);
    EXPECT_EQ(res.fit.aperture, 0.0);
    for (const dfx::DofBin& b : res.bins)
        EXPECT_LT(b.radius, 0.5);
}

// Oracle: with the focus given, only the aperture is fitted (same tolerance).
TEST(DofEstimate, GivenFocusFitsTheAperture)
{
    const ImageBuf proxy = tilted_plane_proxy();
    const ImageBuf photo = thin_lens_photo(proxy, { 0.02, 3.0 });
    dfx::DofEstimateSettings s;
    s.focus = 3.0;
    const dfx::DofEstimateResult res = dfx::dof_estimate(photo, proxy, s);
    ASSERT_TRUE(res.fit.valid);
    EXPECT_EQ(res.fit.focus, 3.0);
    EXPECT_LT(std::abs(res.fit.aperture / 0.02 - 1), 0.10) << res.fit.aperture;
}

// A plane facing the camera has one depth: focus and aperture cannot be
// separated, so a warning and no lens metadata (the proxy passes through).
TEST(DofEstimate, OneDepthCannotConstrainTheFit)
{
    const ImageBuf proxy = fixtures::make_proxy(
        k_w, k_h, fixtures::plane(Imath::V3d(0, 0, -2), Imath::V3d(0, 0, 1)));
    const ImageBuf photo = thin_lens_photo(proxy, { 0.02, 1.0 });
    const dfx::DofEstimateResult res = dfx::dof_estimate(photo, proxy);
    ASSERT_FALSE(res.has_error()) << res.geterror();
    EXPECT_FALSE(res.fit.valid);
    ASSERT_FALSE(res.warnings().empty());
    EXPECT_NE(res.warnings()[0].find("no lens metadata"), std::string::npos) << res.warnings()[0];
    EXPECT_FALSE(res.proxy.spec().find_attribute("dfx:lens_aperture"));

    // The operator pushes the proxy item itself back.
    static const dfx::DofEstimateOp op;
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    const dfx::Item photo_item = dfx::Item::colour(photo, "lin_rec709");
    const dfx::Item proxy_item = dfx::Item::data(proxy);
    ASSERT_TRUE(op.run(ctx, { photo_item, proxy_item }, dfx::Params(&op.decl()), out)) << ctx.error;
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].image.get(), proxy_item.image.get());
    EXPECT_FALSE(ctx.warnings.empty());
}

// Bad input: an error naming the input, no result.
TEST(DofEstimate, BadInputNamesTheInput)
{
    const ImageBuf proxy = tilted_plane_proxy();
    ImageBuf photo(OIIO::ImageSpec(k_w, k_h, 3, OIIO::TypeFloat));
    ImageBuf not_proxy(OIIO::ImageSpec(k_w, k_h, 3, OIIO::TypeFloat));
    dfx::DofEstimateResult r1 = dfx::dof_estimate(photo, not_proxy);
    ASSERT_TRUE(r1.has_error());
    EXPECT_NE(r1.geterror().find("proxy image has no channel 'N.X'"), std::string::npos);
    ImageBuf small(OIIO::ImageSpec(10, 10, 3, OIIO::TypeFloat));
    dfx::DofEstimateResult r2 = dfx::dof_estimate(small, proxy);
    ASSERT_TRUE(r2.has_error());
    EXPECT_NE(r2.geterror().find("the photo is 10x10 but the proxy is 384x256"), std::string::npos);
    dfx::DofEstimateResult r3 = dfx::dof_estimate(ImageBuf(), proxy);
    ASSERT_TRUE(r3.has_error());
    EXPECT_NE(r3.geterror().find("photo"), std::string::npos);
}

// The calibration table decreases with the disc radius beyond half a pixel
// (below it a pixel-integrated disc is the identity), so it can be inverted,
// and it tends to 1 as the edge's blur dwarfs sigma0.
TEST(DofEstimate, CalibrationRatioDecreases)
{
    double prev = dfx::disc_gradient_ratio(0.5, 1.5);
    EXPECT_DOUBLE_EQ(dfx::disc_gradient_ratio(0.0, 1.5), dfx::disc_gradient_ratio(0.45, 1.5));
    for (double r = 0.75; r <= 20; r += 0.25) {
        const double R = dfx::disc_gradient_ratio(r, 1.5);
        EXPECT_LT(R, prev) << r;
        prev = R;
    }
    EXPECT_LT(prev, 1.02);
    EXPECT_GT(prev, 1.0);
}
