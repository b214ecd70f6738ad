// SPDX-License-Identifier: Apache-2.0
// Tiles (core/include/dfx/tiles.h): bands that partition the image, crops that
// keep the display window, a paste that gives the original back bit for bit
// (oracle: the image the tiles were cut from) and refuses tiles that do not
// make one image. Also the per-frame seed of OpContext (dfx/operator.h).
#include <algorithm>
#include <cstring>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include <dfx/operator.h>
#include <dfx/tiles.h>

using namespace dfx;
using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::ROI;

namespace {

// A W x H image at origin (x0, y0) with random float pixels (some -0 and
// denormals: a paste must copy bits, not values).
ImageBuf
random_image(int W, int H, int nch, int x0 = 0, int y0 = 0, unsigned seed = 1)
{
    ImageSpec spec(W, H, nch, OIIO::TypeFloat);
    spec.x = spec.full_x = x0;
    spec.y = spec.full_y = y0;
    spec.attribute("dfx:test", "kept");
    ImageBuf b(spec);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1, 1);
    std::vector<float> px(size_t(W) * H * nch);
    for (float& v : px)
        v = u(rng);
    px[0] = -0.0f;
    px[1] = 1e-40f;
    b.set_pixels(b.roi(), OIIO::TypeFloat, px.data());
    return b;
}

std::vector<float>
pixels(const ImageBuf& b)
{
    std::vector<float> px(size_t(b.spec().image_pixels()) * b.nchannels());
    b.get_pixels(b.roi(), OIIO::TypeFloat, px.data());
    return px;
}

} // namespace

TEST(Tiles, ParseTile)
{
    TileSplit t;
    std::string why;
    EXPECT_TRUE(parse_tile("1/1", t, &why));
    EXPECT_TRUE(parse_tile("3/4", t, &why));
    EXPECT_EQ(t.index, 3);
    EXPECT_EQ(t.count, 4);
    for (const char* bad :
        { "0/4", "5/4", "1/0", "a/2", "1", "1/", "/2", "-1/2", "1/65537", "1.5/2" }) {
        EXPECT_FALSE(parse_tile(bad, t, &why)) << bad;
        EXPECT_NE(why.find(bad), std::string::npos) << why;
    }
}

TEST(Tiles, TileBandIsParseThenRoi)
{
    // Oracle: parse_tile and tile_roi, which the tests above check.
    ImageSpec spec(5, 48, 3, OIIO::TypeFloat);
    spec.y = -7;
    TileSplit t;
    ROI roi;
    std::string why;
    EXPECT_TRUE(tile_band(spec, "", t, roi, &why));
    EXPECT_FALSE(t.defined());
    EXPECT_FALSE(roi.defined());
    EXPECT_TRUE(tile_band(spec, "3/4", t, roi, &why));
    EXPECT_EQ(t.index, 3);
    EXPECT_EQ(t.count, 4);
    EXPECT_EQ(roi, tile_roi(spec, { 3, 4 }));
    EXPECT_FALSE(tile_band(spec, "5/4", t, roi, &why));
    std::string parse_why;
    EXPECT_FALSE(parse_tile("5/4", t, &parse_why));
    EXPECT_EQ(why, parse_why);
}

TEST(Tiles, BandsPartitionTheDataWindow)
{
    // Brute force: every row of the data window is in exactly one band, bands
    // are contiguous and in order, for heights below, at and above the count.
    for (int H : { 1, 2, 7, 48, 1001 })
        for (int n : { 1, 2, 3, 8, 13 }) {
            ImageSpec spec(5, H, 3, OIIO::TypeFloat);
            spec.y = -7;
            std::vector<int> hits(size_t(H), 0);
            int previous_end = spec.y;
            for (int i = 1; i <= n; ++i) {
                const ROI r = tile_roi(spec, { i, n });
                EXPECT_EQ(r.ybegin, previous_end);
                EXPECT_EQ(r.xbegin, 0);
                EXPECT_EQ(r.xend, 5);
                previous_end = r.yend;
                for (int y = r.ybegin; y < r.yend; ++y)
                    ++hits[size_t(y - spec.y)];
                EXPECT_LE(r.height(), (H + n - 1) / n); // balanced: at most ceil(H/n)
            }
            EXPECT_EQ(previous_end, spec.y + H);
            for (int h : hits)
                EXPECT_EQ(h, 1) << "H " << H << " n " << n;
        }
}

TEST(Tiles, CropsPastedBackAreTheImage)
{
    const ImageBuf image = random_image(37, 23, 8, 3, -2);
    for (int n : { 1, 2, 5, 23 }) {
        std::vector<ImageBuf> tiles(static_cast<size_t>(n));
        std::vector<const ImageBuf*> ptrs;
        for (int i = 1; i <= n; ++i) {
            ASSERT_TRUE(crop_to(tiles[size_t(i - 1)], image, tile_roi(image.spec(), { i, n })));
            const ImageSpec& s = tiles[size_t(i - 1)].spec();
            EXPECT_EQ(s.nchannels, 8); // every channel, not only the band's roi channels
            EXPECT_EQ(s.full_width, 37);
            EXPECT_EQ(s.full_height, 23);
            EXPECT_EQ(s.full_y, -2);
            ptrs.push_back(&tiles[size_t(i - 1)]);
        }
        // In any order.
        std::reverse(ptrs.begin(), ptrs.end());
        ImageBuf merged;
        std::string why;
        ASSERT_TRUE(paste_tiles(merged, ptrs, {}, &why)) << why;
        EXPECT_EQ(merged.roi(), image.roi());
        EXPECT_EQ(merged.spec().get_string_attribute("dfx:test"), "kept");
        const std::vector<float> a = pixels(image), b = pixels(merged);
        ASSERT_EQ(a.size(), b.size());
        EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(float)), 0) << "n " << n;
    }
}

TEST(Tiles, EqualOverlapsAreAcceptedDifferentOnesAndGapsRefused)
{
    const ImageBuf image = random_image(16, 12, 3);
    ImageBuf top, bottom, middle, other_top;
    ASSERT_TRUE(crop_to(top, image, ROI(0, 16, 0, 7)));
    ASSERT_TRUE(crop_to(bottom, image, ROI(0, 16, 5, 12))); // rows 5, 6 shared
    ImageBuf merged;
    std::string why;
    EXPECT_TRUE(paste_tiles(merged, { &top, &bottom }, { "top", "bottom" }, &why)) << why;
    // The whole image with a tile of it: a full output every tile wrote.
    EXPECT_TRUE(paste_tiles(merged, { &image, &top }, {}, &why)) << why;

    const ImageBuf other = random_image(16, 12, 3, 0, 0, 2);
    ASSERT_TRUE(crop_to(other_top, other, ROI(0, 16, 0, 7)));
    EXPECT_FALSE(paste_tiles(merged, { &other_top, &bottom }, { "a.exr", "b.exr" }, &why));
    EXPECT_NE(why.find("'a.exr' and 'b.exr' overlap at pixel (0, 5)"), std::string::npos) << why;

    ASSERT_TRUE(crop_to(middle, image, ROI(0, 16, 8, 12)));
    EXPECT_FALSE(paste_tiles(merged, { &top, &middle }, {}, &why));
    EXPECT_NE(why.find("16 pixels of the 16x12 image are in none of the 2 tiles, the first at "
                       "(0, 7)"),
        std::string::npos)
        << why;

    const ImageBuf wider = random_image(17, 12, 3);
    EXPECT_FALSE(paste_tiles(merged, { &image, &wider }, { "a", "b" }, &why));
    EXPECT_NE(why.find("display window"), std::string::npos) << why;
    const ImageBuf four = random_image(16, 12, 4);
    EXPECT_FALSE(paste_tiles(merged, { &image, &four }, { "a", "b" }, &why));
    EXPECT_NE(why.find("channels"), std::string::npos) << why;
    EXPECT_FALSE(paste_tiles(merged, {}, {}, &why));
}

TEST(FrameSeed, VariesWithTheFrameUnlessFixedOrNoFrame)
{
    OpContext ctx;
    EXPECT_EQ(ctx.seed_for_frame(7, false), 7u); // a single run: the seed as given
    std::set<unsigned> seeds;
    for (int f = -3; f < 200; ++f) {
        ctx.frame = f;
        const unsigned s = ctx.seed_for_frame(7, false);
        EXPECT_LT(s, 1u << 31); // the seed= range
        seeds.insert(s);
        EXPECT_EQ(ctx.seed_for_frame(7, true), 7u); // seed= given: fixed
        EXPECT_EQ(s, ctx.seed_for_frame(7, false)); // deterministic
    }
    EXPECT_EQ(seeds.size(), 203u); // no two frames share a seed here
    ctx.frame = 1;
    EXPECT_NE(ctx.seed_for_frame(7, false), ctx.seed_for_frame(8, false));
}
