// SPDX-License-Identifier: Apache-2.0
// DifferentialComposite against its closed form (computed here in double) and
// against the same formula built from an independent oiiotool chain.
#include <gtest/gtest.h>

#include <cstring>

#include <OpenImageIO/imagebufalgo.h>

#include <dfx/color.h>

#include "differential_composite.h"
#include "dfx_test_util.h"

using namespace dfx;
using OIIO::ImageBuf;

namespace {

struct Quad {
    ImageBuf I, aug, naug, M;
};

Quad
random_quad(int w, int h, int nch, int seed)
{
    return { dfx_test::make_noise(w, h, nch, seed, 0.0f, 4.0f),
        dfx_test::make_noise(w, h, nch, seed + 1, 0.0f, 4.0f),
        dfx_test::make_noise(w, h, nch, seed + 2, 0.0f, 4.0f),
        dfx_test::make_noise(w, h, 1, seed + 3, 0.0f, 1.0f) };
}

} // namespace

TEST(DifferentialComposite, MatchesTheClosedForm)
{
    const Quad q = random_quad(37, 23, 4, 11);
    ImageBuf out = differential_composite(q.I, q.aug, q.naug, q.M);
    ASSERT_FALSE(out.has_error()) << out.geterror();
    double worst = 0;
    for (int y = 0; y < 23; ++y)
        for (int x = 0; x < 37; ++x)
            for (int c = 0; c < 4; ++c) {
                const double m = q.M.getchannel(x, y, 0, 0);
                const double expected = m * q.aug.getchannel(x, y, 0, c)
                    + (1 - m)
                        * (q.aug.getchannel(x, y, 0, c) + q.I.getchannel(x, y, 0, c)
                            - q.naug.getchannel(x, y, 0, c));
                worst = std::max(worst, std::abs(out.getchannel(x, y, 0, c) - expected));
            }
    // float evaluation of values up to 4: a few ulps.
    EXPECT_LT(worst, 1e-6);
}

TEST(DifferentialComposite, MatchesAnOiiotoolChain)
{
    // Oracle: I_f = M*I_aug + (1-M)*(I_aug + I - I_naug) written with oiiotool's
    // --sub/--add/--mul/--ch, an implementation that shares no code with ours.
    dfx_test::TempDir dir;
    const Quad q = random_quad(64, 32, 3, 5);
    ASSERT_TRUE(q.I.write(dir.file("I.exr"), OIIO::TypeFloat));
    ASSERT_TRUE(q.aug.write(dir.file("aug.exr"), OIIO::TypeFloat));
    ASSERT_TRUE(q.naug.write(dir.file("naug.exr"), OIIO::TypeFloat));
    ASSERT_TRUE(q.M.write(dir.file("M.exr"), OIIO::TypeFloat));
    const std::string d = dir.path().string() + "/";
    // M3 = M broadcast to RGB; one_minus = 1 - M3.
    const std::string cmd = "oiiotool " + d + "M.exr --ch 0,0,0 --label M3 " + d
        + "aug.exr M3 --mul --label term1 " + d + "aug.exr " + d + "I.exr --add " + d
        + "naug.exr --sub --label inner "
        + "M3 --mulc -1 --addc 1 inner --mul term1 --add -d float -o " + d + "oiio.exr";
    auto r = dfx_test::run_command(cmd);
    ASSERT_EQ(r.exit_code, 0) << cmd << "\n" << r.output;
    ImageBuf theirs(d + "oiio.exr");
    ASSERT_TRUE(theirs.read(0, 0, true, OIIO::TypeFloat));
    ImageBuf ours = differential_composite(q.I, q.aug, q.naug, q.M);
    EXPECT_LE(dfx_test::max_abs_difference(ours, theirs), 1e-6);

    // And the same through the host and its plugin.
    r = dfx_test::run_command(dfx_test::dfxtool_path() + " " + d + "I.exr " + d + "aug.exr " + d
        + "naug.exr " + d + "M.exr --diffcomp -o " + d + "host.exr");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    ImageBuf host(d + "host.exr");
    ASSERT_TRUE(host.read(0, 0, true, OIIO::TypeFloat));
    EXPECT_LE(dfx_test::max_abs_difference(host, theirs), 1e-6);
}

TEST(DifferentialComposite, IdentityReturnsThePhotoBitExactly)
{
    const Quad q = random_quad(31, 17, 3, 21);
    ImageBuf zero(q.M.spec());
    OIIO::ImageBufAlgo::zero(zero);
    ASSERT_TRUE(differential_composite_is_identity(q.aug, q.aug, zero));
    ImageBuf out = differential_composite(q.I, q.aug, q.aug, zero);
    ASSERT_EQ(out.spec().image_bytes(), q.I.spec().image_bytes());
    EXPECT_EQ(std::memcmp(out.localpixels(), q.I.localpixels(), q.I.spec().image_bytes()), 0);
    // Not an identity when M has one non-zero pixel, or the renders differ.
    ImageBuf m = zero;
    const float one = 1.0f;
    m.setpixel(3, 4, &one, 1);
    EXPECT_FALSE(differential_composite_is_identity(q.aug, q.aug, m));
    EXPECT_FALSE(differential_composite_is_identity(q.aug, q.naug, zero));
}

TEST(DifferentialComposite, OperatorPassesTheInputThrough)
{
    // The identity case is detected and the very same image is pushed back.
    const Quad q = random_quad(16, 8, 3, 2);
    ImageBuf zero(q.M.spec());
    OIIO::ImageBufAlgo::zero(zero);
    std::vector<Item> inputs = { Item::colour(q.I, "lin_rec709"), Item::colour(q.aug, "lin_rec709"),
        Item::colour(q.aug, "lin_rec709"), Item::data(zero) };
    DifferentialCompositeOp op;
    OpContext ctx;
    Params params(&op.decl());
    std::vector<Item> outputs;
    ASSERT_TRUE(op.run(ctx, inputs, params, outputs)) << ctx.error;
    ASSERT_EQ(outputs.size(), 1u);
    EXPECT_EQ(outputs[0].image.get(), inputs[0].image.get()) << "pass-through, no copy";
}

TEST(DifferentialComposite, PixelsWithoutDropletsAreThePhotoExactly)
{
    // Where M = 0 and I_aug = I_naug, the photo passes bit-exactly even when
    // other pixels are composited: no (a + I) − a rounding.
    Quad q = random_quad(20, 10, 3, 8);
    ImageBuf naug = q.aug;
    ImageBuf m(q.M.spec());
    OIIO::ImageBufAlgo::zero(m);
    const float half = 0.5f, bright[3] = { 9, 9, 9 };
    m.setpixel(2, 2, &half, 1);
    naug.setpixel(2, 2, bright, 3);
    ImageBuf out = differential_composite(q.I, q.aug, naug, m);
    for (int y = 0; y < 10; ++y)
        for (int x = 0; x < 20; ++x) {
            if (x == 2 && y == 2)
                continue;
            for (int c = 0; c < 3; ++c)
                ASSERT_EQ(out.getchannel(x, y, 0, c), q.I.getchannel(x, y, 0, c));
        }
}

TEST(DifferentialComposite, MismatchedSizesNameBothImages)
{
    const Quad q = random_quad(16, 8, 3, 2);
    ImageBuf small = dfx_test::make_noise(8, 8, 3, 1);
    ImageBuf out;
    EXPECT_FALSE(differential_composite(out, q.I, small, q.naug, q.M));
    const std::string why = out.geterror();
    EXPECT_NE(why.find("16x8"), std::string::npos) << why;
    EXPECT_NE(why.find("8x8"), std::string::npos) << why;
    EXPECT_NE(why.find("I_aug"), std::string::npos) << why;
    ImageBuf four = dfx_test::make_noise(16, 8, 4, 1);
    ImageBuf out2;
    EXPECT_FALSE(differential_composite(out2, q.I, q.aug, four, q.M));
    EXPECT_NE(out2.geterror().find("channel count"), std::string::npos);
}

TEST(DifferentialComposite, HonoursRoiAndThreadCount)
{
    const Quad q = random_quad(64, 40, 3, 4);
    ImageBuf one = differential_composite(q.I, q.aug, q.naug, q.M, {}, {}, 1);
    ImageBuf two = differential_composite(q.I, q.aug, q.naug, q.M, {}, {}, 2);
    ASSERT_EQ(std::memcmp(one.localpixels(), two.localpixels(), one.spec().image_bytes()), 0)
        << "bit-identical for any thread count";
    OIIO::ROI roi(10, 30, 5, 25, 0, 1, 0, 3);
    ImageBuf part = differential_composite(q.I, q.aug, q.naug, q.M, {}, roi);
    EXPECT_EQ(part.roi().xbegin, 10);
    EXPECT_EQ(part.roi().yend, 25);
    for (int y = 5; y < 25; ++y)
        for (int x = 10; x < 30; ++x)
            for (int c = 0; c < 3; ++c)
                ASSERT_EQ(part.getchannel(x, y, 0, c), one.getchannel(x, y, 0, c));
}

// alpha=1: the colour is the alpha=0 composite bit for bit, and A is the
// droplets over the photo's alpha (closed form M + (1 − M)·A_I; M when the
// photo has no alpha, appended as a last channel "A").
TEST(DifferentialComposite, AlphaIsTheDropletsOverThePhotosAlpha)
{
    DifferentialCompositeSettings with_alpha;
    with_alpha.alpha = true;
    for (const int nch : { 3, 4 }) {
        Quad q = random_quad(19, 11, nch, 5);
        if (nch == 4) {
            q.I.specmod().channelnames = { "R", "G", "B", "A" };
            q.I.specmod().alpha_channel = 3;
            ImageBuf a01 = dfx_test::make_noise(19, 11, 1, 9, 0.0f, 1.0f);
            OIIO::ImageBufAlgo::paste(q.I, 0, 0, 0, 3, a01);
        }
        const ImageBuf plain = differential_composite(q.I, q.aug, q.naug, q.M);
        const ImageBuf out = differential_composite(q.I, q.aug, q.naug, q.M, with_alpha);
        ASSERT_FALSE(out.has_error()) << out.geterror();
        ASSERT_EQ(out.nchannels(), 4) << nch;
        EXPECT_EQ(out.spec().alpha_channel, 3);
        EXPECT_EQ(out.spec().channelnames[3], "A");
        for (int y = 0; y < 11; ++y)
            for (int x = 0; x < 19; ++x) {
                for (int c = 0; c < 3; ++c)
                    ASSERT_EQ(out.getchannel(x, y, 0, c), plain.getchannel(x, y, 0, c));
                const float m = q.M.getchannel(x, y, 0, 0);
                const float a = nch == 4 ? q.I.getchannel(x, y, 0, 3) : 0.0f;
                EXPECT_NEAR(out.getchannel(x, y, 0, 3), m + (1 - m) * a, 1e-6) << x << "," << y;
            }
    }
}
