// SPDX-License-Identifier: Apache-2.0
// Exposure against its closed form, 2^stops per colour channel.
#include <gtest/gtest.h>

#include <OpenImageIO/imagebufalgo.h>

#include "exposure.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {
ImageBuf
rgba(float r, float g, float b, float a)
{
    ImageSpec spec(4, 3, 4, OIIO::TypeFloat);
    spec.alpha_channel = 3;
    ImageBuf img(spec);
    const float value[4] = { r, g, b, a };
    OIIO::ImageBufAlgo::fill(img, value);
    return img;
}
} // namespace

// Oracle: one stop doubles every colour channel exactly (a power of two);
// alpha is data and stays.
TEST(Exposure, OneStopDoublesColourNotAlpha)
{
    dfx::ExposureSettings s;
    s.stops = 1.0f;
    const ImageBuf out = dfx::exposure(rgba(0.1f, 0.2f, 0.3f, 0.5f), s);
    ASSERT_FALSE(out.has_error()) << out.geterror();
    float px[4];
    out.getpixel(2, 1, px, 4);
    EXPECT_EQ(px[0], 0.2f);
    EXPECT_EQ(px[1], 0.4f);
    EXPECT_EQ(px[2], 0.6f);
    EXPECT_EQ(px[3], 0.5f);
}

// Identity is free: stops=0 gives the input item back, the same image.
TEST(Exposure, ZeroStopsIsTheIdentity)
{
    static const dfx::ExposureOp op;
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    const dfx::Item in = dfx::Item::colour(rgba(0.1f, 0.2f, 0.3f, 1), "lin_rec709");
    ASSERT_TRUE(op.run(ctx, { in }, dfx::Params(&op.decl()), out)) << ctx.error;
    EXPECT_EQ(out[0].image.get(), in.image.get());
    EXPECT_EQ(op.decl().find_param("stops")->default_value, "0");
}
