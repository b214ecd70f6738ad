// SPDX-License-Identifier: Apache-2.0
// Grain against a synthetic photo of known noise (issue 12): a smooth ramp
// (levels 0.1-0.8) plus heteroscedastic Gaussian noise σ²_c(I) = a_c + b_c·I
// (different per channel) made spatially correlated by the separable kernel
// [β, 1, β] (std::mt19937, independent of the operator's hash). A noise-free
// "render" replaces two flat squares; after --grain their noise must match the
// photo's model within 10 % in σ per channel and level (the figure),
// and the unchanged pixels must be bit-identical.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "grain.h"

using OIIO::ImageBuf;

namespace {

constexpr int k_w = 320, k_h = 256;
constexpr double k_a[3] = { 4e-5, 2e-5, 6e-5 };
constexpr double k_b[3] = { 2e-3, 1.2e-3, 3e-3 };
constexpr double k_beta = 0.3; // lag-1 correlation 2β/(1 + 2β²) = 0.508
// The two rendered squares: x ∈ [40, 120) at level 0.3 and [200, 280) at 0.6, y ∈ [88, 168).
constexpr int k_y0 = 88, k_y1 = 168;
struct Square {
    int x0, x1;
    double level;
};
constexpr Square k_squares[2] = { { 40, 120, 0.3 }, { 200, 280, 0.6 } };

double
ramp(int x)
{
    return 0.1 + 0.7 * (x + 0.5) / k_w;
}

ImageBuf
noisy_photo()
{
    std::mt19937 rng(1234);
    std::normal_distribution<double> gauss;
    const int pad = 1;
    const int W = k_w + 2 * pad, H = k_h + 2 * pad;
    std::vector<double> z(size_t(W) * H * 3);
    for (double& v : z)
        v = gauss(rng);
    const double k[3] = { k_beta, 1, k_beta }, norm = 1.0 / (1 + 2 * k_beta * k_beta);
    ImageBuf photo(OIIO::ImageSpec(k_w, k_h, 3, OIIO::TypeFloat));
    for (int y = 0; y < k_h; ++y)
        for (int x = 0; x < k_w; ++x) {
            float px[3];
            for (int c = 0; c < 3; ++c) {
                double n = 0;
                for (int j = -1; j <= 1; ++j)
                    for (int i = -1; i <= 1; ++i)
                        n += k[i + 1] * k[j + 1]
                            * z[(size_t(y + pad + j) * W + x + pad + i) * 3 + c];
                const double I = ramp(x);
                px[c] = float(I + std::sqrt(k_a[c] + k_b[c] * I) * n * norm);
            }
            photo.setpixel(x, y, px, 3);
        }
    return photo;
}

// The composite: the photo with the squares replaced by flat render values, and M.
void
rendered(const ImageBuf& photo, ImageBuf& final_image, ImageBuf& M)
{
    final_image.copy(photo);
    M.reset(OIIO::ImageSpec(k_w, k_h, 1, OIIO::TypeFloat));
    for (const Square& s : k_squares)
        for (int y = k_y0; y < k_y1; ++y)
            for (int x = s.x0; x < s.x1; ++x) {
                const float v[3] = { float(s.level), float(s.level), float(s.level) }, one = 1;
                final_image.setpixel(x, y, v, 3);
                M.setpixel(x, y, &one, 1);
            }
}

struct Stats {
    double sigma, rho;
};

// σ and lag-1 correlation (horizontal) of a region around `signal` (the
// known noise-free value at x).
template <class Signal>
Stats
region_stats(const ImageBuf& img, const Square& s, int c, Signal signal)
{
    double sq = 0, lag = 0, n = 0, lag_n = 0;
    for (int y = k_y0; y < k_y1; ++y)
        for (int x = s.x0; x < s.x1; ++x) {
            const double e = img.getchannel(x, y, 0, c) - signal(x);
            sq += e * e, ++n;
            if (x + 1 < s.x1)
                lag += e * (img.getchannel(x + 1, y, 0, c) - signal(x + 1)), ++lag_n;
        }
    return { std::sqrt(sq / n), (lag / lag_n) / (sq / n) };
}

} // namespace

// Oracle: the closed-form noise of the synthetic photo, σ_c(I) = sqrt(a_c + b_c·I)
// and lag-1 correlation 0.508; tolerance 10 % in σ (issue 12), 0.1 in ρ.
TEST(Grain, RenderedFlatRegionGetsThePhotosNoise)
{
    const ImageBuf photo = noisy_photo();
    ImageBuf final_image, M;
    rendered(photo, final_image, M);
    const dfx::GrainResult res = dfx::grain(photo, final_image, M);
    ASSERT_FALSE(res.has_error()) << res.geterror();
    ASSERT_EQ(res.channels.size(), 3u);
    EXPECT_EQ(res.changed, 2L * 80 * 80);
    const double rho_true = 2 * k_beta / (1 + 2 * k_beta * k_beta);
    for (int c = 0; c < 3; ++c) {
        const dfx::GrainChannel& ch = res.channels[size_t(c)];
        std::printf("  channel %d: fitted a %.3g (true %.3g), b %.4g (true %.4g), rho %.3f "
                    "(true %.3f)\n",
            c, ch.a, k_a[c], ch.b, k_b[c], ch.rho, rho_true);
        EXPECT_NEAR(ch.rho, rho_true, 0.1) << c;
        for (const Square& s : k_squares) {
            const Stats st = region_stats(res.image, s, c, [&](int) { return s.level; });
            const double truth = std::sqrt(k_a[c] + k_b[c] * s.level);
            // The same region of the photo itself (what the render replaced).
            const Stats ph = region_stats(photo, s, c, ramp);
            std::printf("  channel %d level %.1f: sigma %.5f, true %.5f (%+.1f %%), photo's "
                        "region %.5f; rho %.3f (photo %.3f)\n",
                c, s.level, st.sigma, truth, 100 * (st.sigma / truth - 1), ph.sigma, st.rho,
                ph.rho);
            EXPECT_LT(std::abs(st.sigma / truth - 1), 0.10) << c << " " << s.level;
            EXPECT_NEAR(st.rho, rho_true, 0.1) << c << " " << s.level;
        }
    }
    float a[3];
    ASSERT_TRUE(
        res.image.spec().getattribute("dfx:grain_a", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 3), a));
    EXPECT_FLOAT_EQ(a[1], float(res.channels[1].a));
}

// Unchanged pixels are the final's bits; the same seed gives the same bits for
// any thread count; another seed other grain.
TEST(Grain, DeterministicAndOnlyChangedPixels)
{
    const ImageBuf photo = noisy_photo();
    ImageBuf final_image, M;
    rendered(photo, final_image, M);
    const dfx::GrainResult r1 = dfx::grain(photo, final_image, M, {}, {}, 1);
    const dfx::GrainResult r2 = dfx::grain(photo, final_image, M, {}, {}, 2);
    dfx::GrainSettings other;
    other.seed = 7;
    const dfx::GrainResult r3 = dfx::grain(photo, final_image, M, other, {}, 2);
    long same_as_final = 0, differ_12 = 0, differ_13 = 0, changed = 0;
    for (int y = 0; y < k_h; ++y)
        for (int x = 0; x < k_w; ++x) {
            float f[3], a[3], b[3], c3[3];
            final_image.getpixel(x, y, f, 3);
            r1.image.getpixel(x, y, a, 3);
            r2.image.getpixel(x, y, b, 3);
            r3.image.getpixel(x, y, c3, 3);
            const bool inside = M.getchannel(x, y, 0, 0) > 0;
            changed += inside;
            for (int c = 0; c < 3; ++c) {
                if (!inside)
                    same_as_final += std::memcmp(&a[c], &f[c], sizeof(float)) == 0;
                differ_12 += std::memcmp(&a[c], &b[c], sizeof(float)) != 0;
                differ_13 += inside && a[c] != c3[c];
            }
        }
    EXPECT_EQ(same_as_final, 3L * (k_w * k_h - changed));
    EXPECT_EQ(differ_12, 0);
    EXPECT_GT(differ_13, 3 * changed * 9 / 10);
}

// A changed pixel that keeps the photo's noise (M = 0, a caustic brightening
// by 0.2) only gets what its new level lacks: total σ = σ(I + 0.2), not more.
TEST(Grain, KeptPhotoNoiseIsNotDoubled)
{
    const ImageBuf photo = noisy_photo();
    ImageBuf final_image;
    final_image.copy(photo);
    ImageBuf M(OIIO::ImageSpec(k_w, k_h, 1, OIIO::TypeFloat)); // zero
    const Square s = k_squares[0];
    for (int y = k_y0; y < k_y1; ++y)
        for (int x = s.x0; x < s.x1; ++x) {
            float px[3];
            photo.getpixel(x, y, px, 3);
            for (float& v : px)
                v += 0.2f;
            final_image.setpixel(x, y, px, 3);
        }
    const dfx::GrainResult res = dfx::grain(photo, final_image, M);
    ASSERT_FALSE(res.has_error()) << res.geterror();
    for (int c = 0; c < 3; ++c) {
        // The ramp is not flat over the square: remove it before measuring.
        double sq = 0, n = 0;
        for (int y = k_y0; y < k_y1; ++y)
            for (int x = s.x0; x < s.x1; ++x) {
                const double e = res.image.getchannel(x, y, 0, c) - ramp(x) - 0.2;
                sq += e * e, ++n;
            }
        const double level = ramp((s.x0 + s.x1) / 2) + 0.2;
        const double truth = std::sqrt(k_a[c] + k_b[c] * level);
        EXPECT_LT(std::abs(std::sqrt(sq / n) / truth - 1), 0.10) << c;
    }
}

// Closed form of the synthesis kernel: β from ρ inverts ρ = 2β/(1 + 2β²), and
// the hashed grain has unit variance and that lag-1 correlation (brute force
// over 256² pixels: standard errors ≈ 0.01).
TEST(Grain, SynthesisMatchesItsCorrelation)
{
    for (double rho : { -0.3, 0.0, 0.25, 0.5, 0.7 }) {
        const double beta = dfx::grain_beta(rho);
        EXPECT_NEAR(2 * beta / (1 + 2 * beta * beta), rho, 1e-12);
        double sq = 0, lag = 0, n = 0;
        for (int y = 0; y < 256; ++y)
            for (int x = 0; x < 256; ++x) {
                const double v = dfx::grain_value(x, y, 1, 3, beta);
                sq += v * v, lag += v * dfx::grain_value(x + 1, y, 1, 3, beta), ++n;
            }
        EXPECT_NEAR(sq / n, 1.0, 0.03) << rho;
        EXPECT_NEAR(lag / sq, rho, 0.03) << rho;
    }
}

// Nothing changed: the final item itself comes back; bad input names the input.
TEST(Grain, IdentityAndBadInput)
{
    const ImageBuf photo = noisy_photo();
    ImageBuf M(OIIO::ImageSpec(k_w, k_h, 1, OIIO::TypeFloat));
    static const dfx::GrainOp op;
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    const dfx::Item p = dfx::Item::colour(photo, "lin_rec709");
    const dfx::Item f = dfx::Item::colour(photo, "lin_rec709");
    const dfx::Item m = dfx::Item::data(M);
    ASSERT_TRUE(op.run(ctx, { p, f, m }, dfx::Params(&op.decl()), out)) << ctx.error;
    EXPECT_EQ(out[0].image.get(), f.image.get());

    ImageBuf small(OIIO::ImageSpec(8, 8, 3, OIIO::TypeFloat));
    dfx::GrainResult r1 = dfx::grain(photo, small, M);
    ASSERT_TRUE(r1.has_error());
    EXPECT_NE(r1.geterror().find("final composite (second input)"), std::string::npos);
    ImageBuf nan_final;
    nan_final.copy(photo);
    const float bad[3] = { NAN, 0, 0 };
    nan_final.setpixel(3, 4, bad, 3);
    dfx::GrainResult r2 = dfx::grain(photo, nan_final, M);
    ASSERT_TRUE(r2.has_error());
    EXPECT_NE(r2.geterror().find("non-finite value at pixel (3, 4)"), std::string::npos)
        << r2.geterror();
}
