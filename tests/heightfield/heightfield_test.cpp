// SPDX-License-Identifier: Apache-2.0
// StrokeToHeightfield: the EDT, the components and the height profile.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>

#include "edt.h"
#include <OpenImageIO/imagebufalgo.h>

#include "stroke_to_heightfield.h"

using OIIO::ImageBuf;
using OIIO::ImageSpec;

namespace {

// Brute-force oracle: squared distance from each mask pixel centre to the
// nearest background pixel centre, where the one-pixel frame around the image
// is background too (docs/design.md §5).
std::vector<double>
brute_force_squared_edt(const std::vector<uint8_t>& mask, int w, int h)
{
    std::vector<double> out(mask.size(), 0.0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            if (!mask[size_t(y) * w + x])
                continue;
            double best = 1e300;
            for (int qy = -1; qy <= h; ++qy)
                for (int qx = -1; qx <= w; ++qx) {
                    const bool outside = qx < 0 || qy < 0 || qx >= w || qy >= h;
                    if (!outside && mask[size_t(qy) * w + qx])
                        continue;
                    const double dx = qx - x, dy = qy - y;
                    best = std::min(best, dx * dx + dy * dy);
                }
            out[size_t(y) * w + x] = best;
        }
    return out;
}

ImageBuf
mask_image(const std::vector<uint8_t>& mask, int w, int h, float on = 1.0f)
{
    ImageBuf buf(ImageSpec(w, h, 1, OIIO::TypeFloat));
    std::vector<float> v(mask.size());
    for (size_t i = 0; i < v.size(); ++i)
        v[i] = mask[i] ? on : 0.0f;
    buf.set_pixels(buf.roi(), OIIO::TypeFloat, v.data());
    return buf;
}

std::vector<uint8_t>
disc_mask(int w, int h, double cx, double cy, double radius)
{
    std::vector<uint8_t> m(size_t(w) * h, 0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
            m[size_t(y) * w + x] = dx * dx + dy * dy <= radius * radius;
        }
    return m;
}

std::vector<float>
channel(const ImageBuf& buf, int c)
{
    const int w = buf.spec().width, h = buf.spec().height;
    std::vector<float> v(size_t(w) * h);
    OIIO::ROI roi = buf.roi();
    roi.chbegin = c;
    roi.chend = c + 1;
    buf.get_pixels(roi, OIIO::TypeFloat, v.data());
    return v;
}

// Fraction of a droplet's pixels whose height is within 10 % of its peak.
double
plateau_fraction(const std::vector<float>& height)
{
    float peak = 0;
    for (float v : height)
        peak = std::max(peak, v);
    size_t inside = 0, top = 0;
    for (float v : height)
        if (v > 0) {
            ++inside;
            top += v >= 0.9f * peak;
        }
    return double(top) / double(inside);
}

} // namespace

// Oracle: brute force over all background centres. Squared distances are
// integers, so the comparison is exact.
TEST(HeightfieldEdt, EqualsBruteForceExactlyOnRandomMasks)
{
    std::mt19937 rng(12345);
    for (int trial = 0; trial < 300; ++trial) {
        const int w = 1 + int(rng() % 23), h = 1 + int(rng() % 19);
        const double density = (rng() % 100) / 100.0;
        std::vector<uint8_t> mask(size_t(w) * h);
        for (auto& m : mask)
            m = (rng() % 1000) < density * 1000;
        std::vector<double> fast;
        dfx::squared_distance_transform(mask.data(), w, h, fast, trial % 2 ? 1 : 0);
        const std::vector<double> slow = brute_force_squared_edt(mask, w, h);
        ASSERT_EQ(fast.size(), slow.size());
        for (size_t i = 0; i < fast.size(); ++i)
            ASSERT_EQ(fast[i], slow[i])
                << "trial " << trial << " pixel " << i << " (" << w << "x" << h << ")";
    }
}

// Oracle: scipy.ndimage.distance_transform_edt on a 256x192 stroke image,
// shipped as tests/heightfield/data/edt_reference.bin and made by
// scripts/edt_reference.py. Tolerance 1e-6 px (the figure; both are
// exact up to double rounding of a square root).
TEST(HeightfieldEdt, EqualsScipyReference)
{
    const std::string path
        = std::string(DFX_SOURCE_DIR) + "/tests/heightfield/data/edt_reference.bin";
    std::ifstream f(path, std::ios::binary);
    ASSERT_TRUE(f.good()) << path;
    char magic[8];
    int32_t w = 0, h = 0;
    f.read(magic, 8);
    f.read(reinterpret_cast<char*>(&w), 4);
    f.read(reinterpret_cast<char*>(&h), 4);
    ASSERT_EQ(std::memcmp(magic, "DFXEDT01", 8), 0);
    ASSERT_EQ(w, 256);
    ASSERT_EQ(h, 192);
    std::vector<uint8_t> mask(size_t(w) * h);
    std::vector<double> reference(mask.size());
    f.read(reinterpret_cast<char*>(mask.data()), std::streamsize(mask.size()));
    f.read(reinterpret_cast<char*>(reference.data()), std::streamsize(reference.size() * 8));
    ASSERT_TRUE(f.good());
    std::vector<double> squared;
    dfx::squared_distance_transform(mask.data(), w, h, squared);
    double worst = 0;
    size_t inside = 0;
    for (size_t i = 0; i < mask.size(); ++i) {
        worst = std::max(worst, std::abs(std::sqrt(squared[i]) - reference[i]));
        inside += mask[i];
    }
    EXPECT_GT(inside, 10000u);
    EXPECT_LE(worst, 1e-6);
}

TEST(HeightfieldEdt, ImageBorderCountsAsBackground)
{
    // A full 5x5 mask: the distance to the padded frame, min(x+1, y+1, w-x, h-y).
    std::vector<uint8_t> mask(25, 1);
    std::vector<double> squared;
    dfx::squared_distance_transform(mask.data(), 5, 5, squared);
    EXPECT_EQ(squared[0], 1.0);
    EXPECT_EQ(squared[12], 9.0); // centre: 3 pixels to the frame
}

TEST(HeightfieldComponents, EightConnected)
{
    // Two pixels touching by a corner form one component; a separate blob is a second.
    const int w = 6, h = 4;
    std::vector<uint8_t> mask(size_t(w) * h, 0);
    mask[0 * w + 0] = mask[1 * w + 1] = 1; // diagonal pair
    mask[2 * w + 4] = mask[3 * w + 4] = 1; // vertical pair, not touching
    std::vector<int32_t> labels;
    EXPECT_EQ(dfx::label_components(mask.data(), w, h, labels), 2);
    EXPECT_EQ(labels[0], 1);
    EXPECT_EQ(labels[1 * w + 1], 1);
    EXPECT_EQ(labels[2 * w + 4], 2);
    EXPECT_EQ(labels[3 * w + 4], 2);
}

// Closed form with sigma = 0: h = aspect·d_max·(d/d_max)^(1/n), d from the
// brute-force EDT. Float output: tolerance 1e-5 relative.
TEST(Heightfield, ProfileIsTheClosedFormWithoutBlur)
{
    const int w = 40, h = 30;
    auto mask = disc_mask(w, h, 20, 15, 9.3);
    const auto squared = brute_force_squared_edt(mask, w, h);
    double d_max = 0;
    for (double s : squared)
        d_max = std::max(d_max, std::sqrt(s));
    for (bool literal : { false, true }) {
        dfx::HeightfieldSettings options;
        options.sigma = 0;
        options.profile = literal ? dfx::HeightProfile::Literal : dfx::HeightProfile::Root;
        const ImageBuf out
            = dfx::stroke_to_heightfield(mask_image(mask, w, h), options).heightfield;
        ASSERT_FALSE(out.has_error()) << out.geterror();
        EXPECT_EQ(out.spec().channelnames, (std::vector<std::string> { "height", "label" }));
        EXPECT_EQ(out.spec().get_string_attribute("dfx:height_units"), "pixels");
        const auto height = channel(out, 0);
        for (size_t i = 0; i < height.size(); ++i) {
            const double g = std::sqrt(squared[i]) / d_max;
            const double expected = mask[i] ? 0.6 * d_max * std::pow(g, literal ? 4.0 : 0.25) : 0.0;
            ASSERT_NEAR(height[i], expected, 1e-5 * 0.6 * d_max) << i;
        }
    }
}

// A disc centred on a pixel centre has the 8 symmetries of the pixel grid;
// the height field must have them too (tolerance 1e-3·H, the figure;
// in practice only float rounding differs). Radially, the EDT obeys
// R − ρ < d ≤ R − ρ + √2 (nearest background centre lies beyond R, and within
// √2/2 of the point at radius R + √2/2 on the same ray).
TEST(Heightfield, DiscIsRadiallySymmetric)
{
    const int size = 81;
    const double c = 40.5, radius = 30.0;
    auto mask = disc_mask(size, size, c, c, radius);
    dfx::HeightfieldSettings options;
    const ImageBuf out
        = dfx::stroke_to_heightfield(mask_image(mask, size, size), options).heightfield;
    const auto height = channel(out, 0);
    float peak = 0;
    for (float v : height)
        peak = std::max(peak, v);
    ASSERT_GT(peak, 10.0f);
    auto at = [&](int x, int y) { return height[size_t(y) * size + x]; };
    double worst = 0;
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            const int u = x - 40, v = y - 40;
            const int images[8][2] = { { u, v }, { -u, v }, { u, -v }, { -u, -v }, { v, u },
                { -v, u }, { v, -u }, { -v, -u } };
            for (const auto& im : images)
                worst = std::max(worst, double(std::abs(at(x, y) - at(im[0] + 40, im[1] + 40))));
        }
    EXPECT_LE(worst, 1e-3 * peak);

    std::vector<double> squared;
    dfx::squared_distance_transform(mask.data(), size, size, squared);
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            if (!mask[size_t(y) * size + x])
                continue;
            const double rho = std::hypot(x + 0.5 - c, y + 0.5 - c);
            const double d = std::sqrt(squared[size_t(y) * size + x]);
            EXPECT_GT(d, radius - rho);
            EXPECT_LE(d, radius - rho + std::sqrt(2.0) + 1e-12);
        }
}

// "The larger n, the flatter the droplet": the plateau fraction (pixels within
// 10 % of the peak) must grow strictly with n for the default root profile, and
// shrink for the literal g^n (why it is not the default).
TEST(Heightfield, LargerNIsFlatter)
{
    const int w = 120, h = 90;
    auto mask = disc_mask(w, h, 45, 45, 30);
    auto blob = disc_mask(w, h, 85, 40, 20);
    for (size_t i = 0; i < mask.size(); ++i)
        mask[i] |= blob[i]; // two overlapping discs: a non-circular droplet
    double previous_root = 0, previous_literal = 2;
    for (float n : { 1.0f, 2.0f, 3.0f, 4.0f, 8.0f }) {
        dfx::HeightfieldSettings options;
        options.n = n;
        const double root = plateau_fraction(
            channel(dfx::stroke_to_heightfield(mask_image(mask, w, h), options).heightfield, 0));
        options.profile = dfx::HeightProfile::Literal;
        const double literal = plateau_fraction(
            channel(dfx::stroke_to_heightfield(mask_image(mask, w, h), options).heightfield, 0));
        EXPECT_GT(root, previous_root) << "n = " << n;
        if (n > 1.0f) {
            EXPECT_LT(literal, previous_literal) << "n = " << n;
        }
        previous_root = root;
        previous_literal = literal;
    }
}

// The Hadamard product with the mask: a wide Gaussian leaks, but the output is
// exactly 0 (and label 0) on every background pixel.
TEST(Heightfield, ExactlyZeroOutsideTheStrokes)
{
    const int w = 64, h = 48;
    auto mask = disc_mask(w, h, 20, 20, 10);
    auto second = disc_mask(w, h, 45, 30, 6);
    for (size_t i = 0; i < mask.size(); ++i)
        mask[i] |= second[i];
    dfx::HeightfieldSettings options;
    options.sigma = 4.0f;
    const dfx::HeightfieldResult result
        = dfx::stroke_to_heightfield(mask_image(mask, w, h), options);
    const dfx::HeightfieldReport& report = result.report;
    const ImageBuf& out = result.heightfield;
    const auto height = channel(out, 0), label = channel(out, 1);
    EXPECT_EQ(report.droplets, 2);
    for (size_t i = 0; i < mask.size(); ++i) {
        if (mask[i]) {
            EXPECT_GT(height[i], 0.0f);
            EXPECT_TRUE(label[i] == 1.0f || label[i] == 2.0f);
        } else {
            EXPECT_EQ(height[i], 0.0f);
            EXPECT_EQ(label[i], 0.0f);
        }
    }
}

TEST(Heightfield, SameResultForAnyThreadCount)
{
    const int w = 97, h = 61;
    auto mask = disc_mask(w, h, 40, 30, 25);
    const ImageBuf a = dfx::stroke_to_heightfield(mask_image(mask, w, h), {}, {}, 1).heightfield;
    const ImageBuf b = dfx::stroke_to_heightfield(mask_image(mask, w, h), {}, {}, 2).heightfield;
    EXPECT_EQ(channel(a, 0), channel(b, 0));
}

// ---------------------------------------------------------------------------
// Bad input, through the operator (the warnings the user sees).
// ---------------------------------------------------------------------------

namespace {

struct RunResult {
    bool ok = false;
    dfx::OpContext ctx;
    std::vector<dfx::Item> outputs;
};

RunResult
run_op(const ImageBuf& strokes, const std::vector<std::pair<std::string, std::string>>& mods = {})
{
    static dfx::StrokeToHeightfieldOp op;
    dfx::Params params(&op.decl());
    for (const auto& [k, v] : mods) {
        std::string why;
        EXPECT_TRUE(params.set(k, v, &why)) << why;
    }
    RunResult r;
    r.ok = op.run(r.ctx, { dfx::Item::data(strokes, "strokes.png") }, params, r.outputs);
    return r;
}

bool
any_contains(const std::vector<std::string>& messages, const std::string& needle)
{
    for (const auto& m : messages)
        if (m.find(needle) != std::string::npos)
            return true;
    return false;
}

} // namespace

TEST(HeightfieldBadInput, NonBinaryStrokesAreThresholdedWithAWarning)
{
    const int w = 40, h = 40;
    auto mask = disc_mask(w, h, 20, 20, 12);
    ImageBuf grey(ImageSpec(w, h, 3, OIIO::TypeFloat));
    std::vector<float> v(size_t(w) * h * 3);
    for (size_t i = 0; i < mask.size(); ++i)
        for (int c = 0; c < 3; ++c)
            v[i * 3 + c] = mask[i] ? 0.8f : 0.1f; // antialiased / JPEG-like
    grey.set_pixels(grey.roi(), OIIO::TypeFloat, v.data());
    RunResult r = run_op(grey);
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(any_contains(r.ctx.warnings, "not binary")) << r.ctx.warnings.size();
    // Thresholded at 0.5: identical to the binary mask's height field.
    const ImageBuf binary = dfx::stroke_to_heightfield(mask_image(mask, w, h)).heightfield;
    EXPECT_EQ(channel(*r.outputs[0].image, 0), channel(binary, 0));
}

TEST(HeightfieldBadInput, StrokesTouchingTheBorderWarn)
{
    const int w = 40, h = 30;
    auto mask = disc_mask(w, h, 0, 15, 10); // cut by the left border
    RunResult r = run_op(mask_image(mask, w, h));
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(any_contains(r.ctx.warnings, "touch the image border"));
    const auto height = channel(*r.outputs[0].image, 0);
    EXPECT_GT(height[15 * w + 0], 0.0f); // the border column is still droplet, finite
    EXPECT_TRUE(std::isfinite(height[15 * w + 0]));
}

TEST(HeightfieldBadInput, OnePixelStrokesAreRemovedWithAWarning)
{
    const int w = 20, h = 20;
    std::vector<uint8_t> mask(size_t(w) * h, 0);
    mask[5 * w + 5] = 1;
    mask[12 * w + 14] = 1;
    RunResult r = run_op(mask_image(mask, w, h));
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(any_contains(r.ctx.warnings, "one-pixel"));
    for (float v : channel(*r.outputs[0].image, 0))
        EXPECT_EQ(v, 0.0f);
    // Kept when asked (min_area=1): a finite, positive droplet.
    RunResult kept = run_op(mask_image(mask, w, h), { { "min_area", "1" } });
    ASSERT_TRUE(kept.ok);
    EXPECT_GT(channel(*kept.outputs[0].image, 0)[5 * w + 5], 0.0f);
}

TEST(HeightfieldBadInput, NoStrokesIsNotAnError)
{
    ImageBuf black(ImageSpec(16, 12, 1, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(black);
    RunResult r = run_op(black);
    ASSERT_TRUE(r.ok) << r.ctx.error;
    EXPECT_TRUE(r.ctx.warnings.empty());
    for (float v : channel(*r.outputs[0].image, 0))
        EXPECT_EQ(v, 0.0f);
    EXPECT_EQ(r.outputs[0].image->spec().get_int_attribute("dfx:droplets", -1), 0);
}

TEST(HeightfieldBadInput, StrokeAreaAboveTheLimitIsAClearError)
{
    std::vector<uint8_t> mask(size_t(100) * 100, 1); // everything white: inverted mask?
    RunResult r = run_op(mask_image(mask, 100, 100), { { "max_area", "5000" } });
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.ctx.error.find("max_area"), std::string::npos) << r.ctx.error;
    EXPECT_NE(r.ctx.error.find("strokes.png"), std::string::npos) << r.ctx.error;
}

TEST(HeightfieldBadInput, EmptyImageIsAClearError)
{
    RunResult r = run_op(ImageBuf());
    EXPECT_FALSE(r.ok);
    EXPECT_NE(r.ctx.error.find("empty"), std::string::npos) << r.ctx.error;
}
