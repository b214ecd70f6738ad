// SPDX-License-Identifier: Apache-2.0
// SHRescale tests. Oracles, each named at its test:
//  - closed forms: a constant panorama gives E = πL; an upper-hemisphere sky
//    gives π(1 + n·up)/2 (exact for the 9-term expansion, docs/design.md §3.3);
//    a panorama equal to one basis function projects to that unit coefficient;
//  - published data: Ramamoorthi–Hanrahan's Grace Cathedral coefficients and
//    the golden irradiances derived from them (docs/design.md §3.4);
//  - brute force: cosine-weighted sums over every texel (exact solid angle) of
//    the real sample panoramas and of synthetic skies with a bright source, for
//    a Fibonacci sphere of normals (pure SH9 and the sun + sky split);
//  - an independent tool: OIIO's TextureSystem environment() lookup;
//  - exact algebra for μ (constant sky, scaled panoramas).
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/texture.h>

#include <Imath/ImathVec.h>

#include <dfx/latlong.h>
#include <dfx/metadata.h>

#include "sh_rescale.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace {

// A W×H panorama filled from a function of the texel-centre direction.
template <class F>
ImageBuf
make_panorama(int W, int H, F radiance)
{
    ImageBuf buf(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            const V3d d = dfx::direction_from_latlong((j + 0.5) / W, (i + 0.5) / H);
            const V3d v = radiance(d);
            const float px[3] = { float(v.x), float(v.y), float(v.z) };
            buf.setpixel(j, i, px, 3);
        }
    return buf;
}

dfx::Sh9
project(const ImageBuf& pano, V3d exclude_dir = V3d(0, 1, 0), double exclude_radius = 0,
    int nthreads = 0)
{
    dfx::ShProjection p;
    std::string why;
    EXPECT_TRUE(dfx::sh_project(pano, p, &why, exclude_dir, exclude_radius, nthreads)) << why;
    return p.coeffs;
}

std::vector<V3d>
fibonacci_sphere(int n)
{
    std::vector<V3d> out;
    const double golden = dfx::k_pi * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
        const double y = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1.0 - y * y);
        out.emplace_back(r * std::cos(golden * i), y, r * std::sin(golden * i));
    }
    return out;
}

TEST(ShRescale, ConstantPanoramaGivesPiL)
{
    // Closed form: E(n) = ∫ L max(n·ω, 0) dω = πL for every n. Tolerance 1e-4
    // relative: the per-row solid angle is exact, so only rounding remains.
    const V3d L(1.0, 2.0, 0.5);
    const dfx::Sh9 c = project(make_panorama(64, 32, [&](const V3d&) { return L; }));
    for (const V3d& n : fibonacci_sphere(50)) {
        const V3d e = dfx::sh9_irradiance(c, n);
        for (int ch = 0; ch < 3; ++ch)
            EXPECT_NEAR(e[ch], dfx::k_pi * L[ch], 1e-4 * dfx::k_pi * L[ch]);
    }
}

TEST(ShRescale, UpperHemisphereSky)
{
    // Closed form: a sky of radiance 1 above the horizon (+Y up) gives
    // E(n) = π(1 + n·up)/2; the 9-term expansion of this map is exact (the step
    // has no even bands above 0 and A_l = 0 for odd l > 1), so 1e-3 absolute
    // bounds only the texel discretisation (measured 1.7e-4).
    const dfx::Sh9 c
        = project(make_panorama(256, 128, [](const V3d& d) { return V3d(d.y > 0 ? 1.0 : 0.0); }));
    double worst = 0;
    for (const V3d& n : fibonacci_sphere(200))
        worst = std::max(
            worst, std::abs(dfx::sh9_irradiance(c, n).x - dfx::k_pi * (1.0 + n.y) / 2.0));
    EXPECT_LE(worst, 1e-3);
}

TEST(ShRescale, BasisFunctionsProjectToUnitCoefficients)
{
    // Orthonormality: the map Y_k(ω) projects to coefficient k = 1, others 0.
    // Tolerance 2e-3 from the 128×64 texel quadrature.
    for (int k = 0; k < 9; ++k) {
        const dfx::Sh9 c = project(
            make_panorama(128, 64, [k](const V3d& d) { return V3d(dfx::sh9_basis(d)[k]); }));
        for (int m = 0; m < 9; ++m)
            EXPECT_NEAR(c[m].x, m == k ? 1.0 : 0.0, 2e-3) << "k=" << k << " m=" << m;
    }
}

TEST(ShRescale, GraceCathedralGoldenIrradiance)
{
    // Published coefficients (prefilter.c output, docs/design.md §3.4) and the
    // golden irradiances derived from them, within 1e-5.
    const double table[9][3] = { { 0.078908, 0.043710, 0.054161 }, { 0.039499, 0.034989, 0.060488 },
        { -0.033974, -0.018236, -0.026940 }, { -0.029213, -0.005562, 0.000944 },
        { -0.011141, -0.005090, -0.012231 }, { -0.026240, -0.022401, -0.047479 },
        { -0.015570, -0.009471, -0.014733 }, { 0.056014, 0.021444, 0.013915 },
        { 0.021205, -0.005432, -0.030374 } };
    dfx::Sh9 c;
    for (int k = 0; k < 9; ++k)
        c[k] = V3d(table[k][0], table[k][1], table[k][2]);
    const struct {
        V3d n, e;
    } golden[] = { { V3d(0, 1, 0), V3d(0.105110, 0.079219, 0.126579) },
        { V3d(0, 0, 1), V3d(0.027450, 0.015383, 0.013132) },
        { V3d(1, 0, 0), V3d(0.052991, 0.033061, 0.039583) },
        { V3d(0, -1, 0), V3d(0.024269, 0.007608, 0.002781) } };
    for (const auto& g : golden) {
        const V3d e = dfx::sh9_irradiance(c, g.n);
        for (int ch = 0; ch < 3; ++ch)
            EXPECT_NEAR(e[ch], g.e[ch], 1e-5) << "n=" << g.n << " ch=" << ch;
    }
}

ImageBuf
read_sample(const std::string& name)
{
    ImageBuf buf(std::string(DFX_SOURCE_DIR) + "/samples/panoramas/" + name + ".exr");
    EXPECT_TRUE(buf.read(0, 0, true, OIIO::TypeFloat)) << buf.geterror();
    // DWAB leaves tiny negative texels; the operator clamps them, so does the oracle.
    ImageBuf clamped = OIIO::ImageBufAlgo::clamp(buf, 0.0f);
    return clamped;
}

// The operator's default split parameters, read from its OpDecl (so the test
// follows the defaults a user gets).
dfx::LightExtraction
default_extraction()
{
    static dfx::ShRescaleOp op;
    dfx::LightExtraction e;
    for (const dfx::ParamDesc& p : op.decl().params) {
        if (p.name == "light_threshold")
            e.threshold = std::stod(p.default_value);
        else if (p.name == "light_cluster")
            e.cluster_degrees = std::stod(p.default_value);
        else if (p.name == "max_lights")
            e.max_lights = std::stoi(p.default_value);
    }
    return e;
}

TEST(ShRescale, AgreesWithBruteForceOnRealPanoramas)
{
    // Oracle: brute force over every texel of each sample panorama (512×256, a
    // box average of the 1024×512 file, to keep the test fast) for 200 Fibonacci
    // normals, Rec.709 luminance, E(n) = Σ_t L_t ΔΩ_t max(0, n·ω_t) with the
    // exact texel solid angle and the texel-centre direction.
    //  (a) pure SH9 with the order-2 kernel K2(x) = 1/4 + x/2 + (5/32)(3x² − 1)
    //      (the clamped cosine truncated to l ≤ 2: Σ A_l (2l+1)/(4π) P_l): the SH
    //      closed form must agree exactly, 1e-4 of the mean irradiance (texel
    //      quadrature only) — this checks projection + eq. 13 on real maps;
    //  (b) pure SH9 with the true clamped cosine: the rigorous bound
    //      |E2 − E| ≤ max|K2 − max(x,0)|·Φ = (3/32)·Φ, Φ = ∫L dω, on the SH value
    //      before clamping at 0 (9 coefficients alone miss the issue's 3 % on
    //      7 of the 8 maps: order 2 cannot follow a small source's terminator);
    //  (c) the default model, the sun + sky split (bright texels as exact
    //      directional lights, SH9 of the rest): mean relative error over the
    //      sphere of normals ≤ 3 % on EVERY map (issue #3's target);
    //  each also with a 5° disc around the brightest texel left out of map,
    //  model and brute force alike (what SHRescale fits with exclude_sun).
    const std::vector<V3d> normals = fibonacci_sphere(200);
    const dfx::LightExtraction extraction = default_extraction();
    ASSERT_GT(extraction.threshold, 0.0);
    for (const char* name :
        { "city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset" }) {
        const ImageBuf full = read_sample(name);
        ImageBuf pano
            = OIIO::ImageBufAlgo::resize(full, "box", 0, OIIO::ROI(0, 512, 0, 256, 0, 1, 0, 3));
        const int W = 512, H = 256;
        const V3d sun = dfx::brightest_direction(pano);
        const double radius = 5.0 * dfx::k_pi / 180.0, cos_sun = std::cos(radius);
        for (bool exclude : { false, true }) {
            dfx::ShProjection p;
            std::string why;
            ASSERT_TRUE(dfx::sh_project(pano, p, &why, sun, exclude ? radius : 0.0, 0, extraction))
                << why;
            std::vector<V3d> dirs(W * H);
            std::vector<double> lum(W * H);
            double flux = 0;
            for (int i = 0; i < H; ++i)
                for (int j = 0; j < W; ++j) {
                    float px[3];
                    pano.getpixel(j, i, px, 3);
                    const V3d d = dfx::direction_from_latlong((j + 0.5) / W, (i + 0.5) / H);
                    dirs[i * W + j] = d;
                    lum[i * W + j] = (exclude && d.dot(sun) >= cos_sun)
                        ? 0.0
                        : (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2])
                            * dfx::latlong_texel_solid_angle(i, W, H);
                    flux += lum[i * W + j];
                }
            double sum_rel = 0, max_rel = 0, sum_split = 0, max_split = 0, sum_e = 0, worst_k2 = 0,
                   worst_bound = 0;
            auto luminance
                = [](const V3d& e) { return 0.2126 * e.x + 0.7152 * e.y + 0.0722 * e.z; };
            for (const V3d& n : normals) {
                double brute = 0, brute_k2 = 0;
                for (size_t t = 0; t < dirs.size(); ++t) {
                    const double x = n.dot(dirs[t]);
                    brute += lum[t] * std::max(0.0, x);
                    brute_k2 += lum[t] * (0.25 + 0.5 * x + (5.0 / 32.0) * (3.0 * x * x - 1.0));
                }
                const double sh_raw = luminance(dfx::sh9_irradiance(p.coeffs, n));
                const double sh = std::max(0.0, sh_raw);
                worst_k2 = std::max(worst_k2, std::abs(sh_raw - brute_k2));
                worst_bound = std::max(worst_bound, std::abs(sh_raw - brute));
                const double rel = std::abs(sh - brute) / brute;
                sum_rel += rel;
                max_rel = std::max(max_rel, rel);
                const double split = luminance(dfx::split_irradiance(p.residual, p.lights, n));
                const double rel_split = std::abs(split - brute) / brute;
                sum_split += rel_split;
                max_split = std::max(max_split, rel_split);
                sum_e += brute;
            }
            const double mean_e = sum_e / normals.size();
            EXPECT_LE(worst_k2, 1e-4 * mean_e) << name;
            EXPECT_LE(worst_bound, (3.0 / 32.0) * flux * (1.0 + 1e-6)) << name;
            const double mean_split = sum_split / normals.size();
            EXPECT_LE(mean_split, 0.03) << name << (exclude ? " (sun disc excluded)" : "");
            std::printf("%-9s%s pure SH9: mean %5.2f %%, max %6.2f %% | split: mean %4.2f %%, "
                        "max %5.2f %%, %3zu lights from %4ld texels\n",
                name, exclude ? " (5° sun disc excluded)" : "                       ",
                100 * sum_rel / normals.size(), 100 * max_rel, 100 * mean_split, 100 * max_split,
                p.lights.size(), p.light_texels);
        }
    }
}

// The projection's fast path multiplies float texels by float column weights
// and sums 128 of them in float: on a constant map its E'(n) is off by at most
// 1.9e-6 relative at 512×256 (2.0e-6 at 1024×512, measured), hence 2.5e-6.
const double k_float_allowance = 2.5e-6;

// Oracle for a constant sky K plus bright texels, per channel:
//   E(n) = πK + Σ_t (L_t − K) ΔΩ_t max(0, n·ω_t)   over every texel,
// i.e. brute force of the map's deviation from the sky, plus the constant's
// exact integral (the texel-centre rule applied to the constant itself is off
// by ~1e-5 along the terminator at 512×256, more than what is measured here).
V3d
brute_irradiance(const ImageBuf& pano, const V3d& K, const V3d& n)
{
    const int W = pano.spec().width, H = pano.spec().height;
    V3d e(0.0);
    for (int i = 0; i < H; ++i) {
        const double dw = dfx::latlong_texel_solid_angle(i, W, H);
        for (int j = 0; j < W; ++j) {
            const double x = n.dot(dfx::direction_from_latlong((j + 0.5) / W, (i + 0.5) / H));
            if (x <= 0)
                continue;
            float px[3];
            pano.getpixel(j, i, px, 3);
            e += (V3d(px[0], px[1], px[2]) - K) * (dw * x);
        }
    }
    return e + dfx::k_pi * K;
}

TEST(ShRescale, SplitModelIsExactForConstantSkyPlusBrightTexel)
{
    // Oracle: brute_irradiance (every texel). A constant sky K plus one texel of
    // power P = 20πK (radiance P/ΔΩ): the texel becomes one light at its centre
    // with power L·ΔΩ exactly, and the rest is the constant sky with a one-texel
    // hole, whose only SH9 error is the hole's: ≤ (3/32)·K·ΔΩ (the order-2
    // kernel's largest deviation from max(x,0)), i.e. (3/32)ΔΩ/π relative to
    // E ≥ πK (≈ 1.1e-6 here, the texel sits at 76° latitude where ΔΩ = 3.7e-5),
    // plus k_float_allowance for the projection's float fast path. Pure SH9 must
    // fail by far (the point source's terminator).
    const int W = 512, H = 256, jb = 300, ib = 20;
    const V3d K(1.0, 0.8, 0.6);
    const double dw = dfx::latlong_texel_solid_angle(ib, W, H);
    const V3d Lb = K * (20.0 * dfx::k_pi / dw);
    ImageBuf pano = make_panorama(W, H, [&](const V3d&) { return K; });
    const float hot[3] = { float(Lb.x), float(Lb.y), float(Lb.z) };
    pano.setpixel(jb, ib, hot, 3);
    float stored[3];
    pano.getpixel(jb, ib, stored, 3);
    const V3d power = V3d(stored[0], stored[1], stored[2]) * dw;
    const V3d centre = dfx::direction_from_latlong((jb + 0.5) / W, (ib + 0.5) / H);

    dfx::ShProjection p;
    std::string why;
    ASSERT_TRUE(dfx::sh_project(pano, p, &why, V3d(0, 1, 0), 0, 0, default_extraction())) << why;
    ASSERT_EQ(p.lights.size(), 1u);
    EXPECT_EQ(p.light_texels, 1);
    EXPECT_NEAR(p.lights[0].dir.dot(centre), 1.0, 1e-12);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(p.lights[0].power[c], power[c], 1e-9 * power[c]);

    const double tol = (3.0 / 32.0) * dw / dfx::k_pi + k_float_allowance;
    double worst_split = 0, worst_pure = 0;
    for (const V3d& n : fibonacci_sphere(60)) {
        const V3d brute = brute_irradiance(pano, K, n);
        const V3d split = dfx::split_irradiance(p.residual, p.lights, n);
        const V3d pure = dfx::split_irradiance(p.coeffs, {}, n);
        for (int c = 0; c < 3; ++c) {
            worst_split = std::max(worst_split, std::abs(split[c] - brute[c]) / brute[c]);
            worst_pure = std::max(worst_pure, std::abs(pure[c] - brute[c]) / brute[c]);
        }
    }
    std::printf("constant sky + one texel of 20πK: split max relative error %.2e (tolerance "
                "%.2e), pure SH9 %.2e\n",
        worst_split, tol, worst_pure);
    EXPECT_LE(worst_split, tol);
    EXPECT_GT(worst_pure, 0.05); // the test can fail: 9 coefficients alone are far off
}

TEST(ShRescale, MergedLightIsExactForNormalsSeeingTheWholeDisc)
{
    // Oracle: brute_irradiance (every texel). A constant sky K plus a disc of
    // radius 1.5° and radiance 400K: its texels merge into one light per grid
    // cell (a few at most), with power ω_j·Σ L ΔΩ ω. For every normal that sees
    // the whole disc (n·ω > 0 on all its texels) or none of it, the light part
    // is then exact (the clamped cosine is linear there) and only the hole's
    // SH9 error remains: ≤ (3/32)·K·ΔΩ_disc, relative to E ≥ K(π − ΔΩ_disc);
    // + k_float_allowance.
    const int W = 512, H = 256;
    const V3d K(0.7, 0.8, 1.0), sun = V3d(0.3, 0.7, 0.5).normalized();
    const double cos_r = std::cos(1.5 * dfx::k_pi / 180.0);
    ImageBuf pano
        = make_panorama(W, H, [&](const V3d& d) { return d.dot(sun) > cos_r ? 400.0 * K : K; });
    std::vector<V3d> disc;
    double disc_omega = 0;
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            const V3d d = dfx::direction_from_latlong((j + 0.5) / W, (i + 0.5) / H);
            if (d.dot(sun) > cos_r)
                disc.push_back(d), disc_omega += dfx::latlong_texel_solid_angle(i, W, H);
        }
    dfx::ShProjection p;
    std::string why;
    ASSERT_TRUE(dfx::sh_project(pano, p, &why, V3d(0, 1, 0), 0, 0, default_extraction())) << why;
    EXPECT_EQ(p.light_texels, long(disc.size()));
    EXPECT_GE(p.lights.size(), 1u);
    EXPECT_LE(p.lights.size(), 4u); // a disc narrower than a cell spans at most 2×2 cells
    const double tol = (3.0 / 32.0) * disc_omega / (dfx::k_pi - disc_omega) + k_float_allowance;
    double worst = 0;
    int used = 0;
    for (const V3d& n : fibonacci_sphere(100)) {
        int front = 0;
        for (const V3d& d : disc)
            front += n.dot(d) > 0;
        if (front != 0 && front != int(disc.size()))
            continue; // the disc's terminator crosses it: not exact by construction
        ++used;
        const V3d brute = brute_irradiance(pano, K, n);
        const V3d split = dfx::split_irradiance(p.residual, p.lights, n);
        for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(split[c] - brute[c]) / brute[c]);
    }
    std::printf("1.5° disc of 400K: %zu light(s), max relative error %.2e over %d normals "
                "(tolerance %.2e)\n",
        p.lights.size(), worst, used, tol);
    EXPECT_GE(used, 90);
    EXPECT_LE(worst, tol);
}

TEST(ShRescale, SplitResidualIsTheProjectionWithoutTheLightTexels)
{
    // Independent route: zero the light texels in a copy of the map (the rule
    // recomputed here: luminance > k × the solid-angle mean luminance) and
    // project it with the pure SH9 path; the split's residual must equal it to
    // double rounding (1e-12 of L00: the residual is re-summed block by block,
    // so only the double sums of the rows differ), and the lights must carry
    // exactly those texels. sunrise.exr at 1024×512, no cell dropped.
    const ImageBuf pano = read_sample("sunrise");
    const int W = pano.spec().width, H = pano.spec().height;
    const dfx::LightExtraction extraction = default_extraction();
    dfx::ShProjection p;
    std::string why;
    ASSERT_TRUE(dfx::sh_project(pano, p, &why, V3d(0, 1, 0), 0, 0, extraction)) << why;
    ASSERT_EQ(p.dropped_cells, 0);
    double lum = 0, omega = 0;
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            float px[3];
            pano.getpixel(j, i, px, 3);
            const double dw = dfx::latlong_texel_solid_angle(i, W, H);
            lum += (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2]) * dw, omega += dw;
        }
    EXPECT_NEAR(p.mean_luminance, lum / omega, 1e-6 * lum / omega); // float partial sums
    ImageBuf zeroed = pano;
    long bright = 0;
    V3d power(0.0);
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            float px[3];
            zeroed.getpixel(j, i, px, 3);
            if (0.2126 * px[0] + 0.7152 * px[1] + 0.0722 * px[2] > p.luminance_threshold) {
                ++bright;
                power += V3d(px[0], px[1], px[2]) * dfx::latlong_texel_solid_angle(i, W, H);
                const float zero[3] = { 0, 0, 0 };
                zeroed.setpixel(j, i, zero, 3);
            }
        }
    EXPECT_EQ(p.light_texels, bright);
    ASSERT_GT(bright, 0);
    const dfx::Sh9 reference = project(zeroed);
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(p.residual[k][c], reference[k][c], 1e-12 * p.coeffs[0][c])
                << "k=" << k << " c=" << c;
    // The lights' powers are projections of their texels' Σ L ΔΩ on ω_j: their
    // sum is at most Σ L ΔΩ and, for cells of ≤ 6°, within cos(6°) of it.
    V3d total(0.0);
    for (const dfx::DirectionalLight& l : p.lights)
        total += l.power;
    for (int c = 0; c < 3; ++c) {
        EXPECT_LE(total[c], power[c] * (1 + 1e-9));
        EXPECT_GE(total[c], power[c] * std::cos(6.0 * dfx::k_pi / 180.0));
    }
}

TEST(ShRescale, MappingMatchesDesignAndOiioTextureSystem)
{
    // docs/design.md §1: +X at s = 0.25, +Z at the centre, +Y on row 0.
    const Imath::V2d x = dfx::latlong_from_direction(V3d(1, 0, 0));
    const Imath::V2d z = dfx::latlong_from_direction(V3d(0, 0, 1));
    const Imath::V2d y = dfx::latlong_from_direction(V3d(0, 1, 0));
    EXPECT_NEAR(x.x, 0.25, 1e-12);
    EXPECT_NEAR(x.y, 0.5, 1e-12);
    EXPECT_NEAR(z.x, 0.5, 1e-12);
    EXPECT_NEAR(z.y, 0.5, 1e-12);
    EXPECT_NEAR(y.y, 0.0, 1e-12);

    // Independent tool: OIIO's TextureSystem latlong environment lookup (closest
    // texel, no MIP) must return the texel our mapping names. Every texel holds its
    // own index, so a disagreement of one texel shows.
    const int W = 64, H = 32;
    ImageBuf pano(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            const float v[3] = { float(j), float(i), 1.0f };
            pano.setpixel(j, i, v, 3);
        }
    // No "textureformat"/envmap tag: an OpenEXR latlong envmap makes OIIO use the
    // OpenEXR sample-border convention (texel j at s = j/(W−1)); a plain image uses
    // texel centres at (j + ½)/W, which is docs/design.md §1's convention.
    const std::string path = OIIO::Filesystem::temp_directory_path() + "/dfx_shrescale_env_"
        + std::to_string(::getpid()) + ".exr";
    ASSERT_TRUE(pano.write(path));
    // The shared texture system, never destroyed: OIIO 2.4's own
    // TextureSystem::destroy() of a private one is reported by AddressSanitizer
    // as a new-delete type mismatch inside libOpenImageIO (create and destroy
    // are both the library's; scripts/sanitize.sh runs this test).
    OIIO::TextureSystem* ts = OIIO::TextureSystem::create(/*shared=*/true);
    OIIO::TextureOpt opt;
    opt.interpmode = OIIO::TextureOpt::InterpClosest;
    opt.mipmode = OIIO::TextureOpt::MipModeNoMIP;
    std::vector<V3d> dirs
        = { V3d(1, 0, 0), V3d(0, 0, 1), V3d(-1, 0, 0), V3d(0, 0.999, 0.0447), V3d(0, -0.5, 0.866) };
    std::mt19937 rng(7);
    std::normal_distribution<double> g;
    while (dirs.size() < 200)
        dirs.emplace_back(g(rng), g(rng), g(rng));
    int compared = 0;
    for (V3d d : dirs) {
        d.normalize();
        // Probe the texel our mapping names at a point a quarter texel inside it
        // towards its centre, so that OIIO's filtering (it may interpolate even in
        // "closest" mode) cannot reach a neighbour's value by more than ½.
        const Imath::V2d st = dfx::latlong_from_direction(d);
        const int j = std::min(int(st.x * W), W - 1), i = std::min(int(st.y * H), H - 1);
        if (j == 0 || j == W - 1 || i == 0 || i == H - 1)
            continue; // the seam and the pole rows wrap: values there mix 0 and W−1
        const double s_probe = 0.5 * (st.x + (j + 0.5) / W), t_probe = 0.5 * (st.y + (i + 0.5) / H);
        d = dfx::direction_from_latlong(s_probe, t_probe);
        float result[3] = { -1, -1, -1 };
        const float R[3] = { float(d.x), float(d.y), float(d.z) }, zero[3] = { 0, 0, 0 };
        ASSERT_TRUE(ts->environment(OIIO::ustring(path), opt, OIIO::V3fParam(R),
            OIIO::V3fParam(zero), OIIO::V3fParam(zero), 3, result))
            << ts->geterror();
        EXPECT_EQ(std::lround(result[0]), j) << "d=" << d << " got " << result[0];
        EXPECT_EQ(std::lround(result[1]), i) << "d=" << d << " got " << result[1];
        ++compared;
    }
    EXPECT_GT(compared, 150);
    ts->invalidate(OIIO::ustring(path));
    OIIO::Filesystem::remove(path);
}

TEST(ShRescale, ProjectionIsDeterministicAcrossThreads)
{
    const ImageBuf pano = read_sample("courtyard");
    const dfx::Sh9 a = project(pano, V3d(0, 1, 0), 0, 1), b = project(pano, V3d(0, 1, 0), 0, 2);
    for (int k = 0; k < 9; ++k)
        EXPECT_EQ(a[k], b[k]);
    // The sun + sky split too: rows are merged in order.
    dfx::ShProjection p1, p2;
    std::string why;
    ASSERT_TRUE(dfx::sh_project(pano, p1, &why, V3d(0, 1, 0), 0, 1, default_extraction()));
    ASSERT_TRUE(dfx::sh_project(pano, p2, &why, V3d(0, 1, 0), 0, 2, default_extraction()));
    ASSERT_GT(p1.lights.size(), 0u);
    ASSERT_EQ(p1.lights.size(), p2.lights.size());
    for (int k = 0; k < 9; ++k)
        EXPECT_EQ(p1.residual[k], p2.residual[k]);
    for (size_t j = 0; j < p1.lights.size(); ++j) {
        EXPECT_EQ(p1.lights[j].dir, p2.lights[j].dir);
        EXPECT_EQ(p1.lights[j].power, p2.lights[j].power);
    }
}

// SHRescale's projection is the core one (dfx/sh9.h) when nothing is left out:
// the same row pieces in the same order, so the same bits (3 and 4 channels: the
// fast path's last texel differs).
TEST(ShRescale, ProjectionWithoutExclusionsIsTheCoreSh9Projection)
{
    for (const char* name : { "courtyard", "sunset" }) {
        const ImageBuf pano = read_sample(name);
        const ImageBuf four
            = OIIO::ImageBufAlgo::channels(pano, 4, { 0, 1, 2, -1 }, { 0.0f, 0.0f, 0.0f, 1.0f });
        for (const ImageBuf* map : { static_cast<const ImageBuf*>(&pano), &four }) {
            dfx::ShProjection ours;
            dfx::Sh9 core;
            std::string why;
            ASSERT_TRUE(dfx::sh_project(*map, ours, &why)) << why;
            ASSERT_TRUE(dfx::sh9_project(*map, core, &why)) << why;
            for (int k = 0; k < 9; ++k)
                EXPECT_EQ(ours.coeffs[k], core[k])
                    << name << " " << map->nchannels() << " ch, " << k;
        }
    }
}

// ---------------------------------------------------------------------------
// μ and the operator
// ---------------------------------------------------------------------------

// A PROXY with normal n(x, y) everywhere (A = 1) and a SOLVE with strokes where
// `stroke(x, y)`, L_env and C model metadata.
template <class N, class S>
std::pair<dfx::Item, dfx::Item>
proxy_and_solve(
    int w, int h, N normal, S stroke, const V3d& l_env, const char* cmodel = "hemisphere")
{
    OIIO::ImageSpec ps(w, h, 7, OIIO::TypeFloat);
    ps.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    ImageBuf proxy(ps);
    OIIO::ImageSpec ss(w, h, 5, OIIO::TypeFloat);
    ss.channelnames = { "albedo.R", "albedo.G", "albedo.B", "specular.k", "stroke.mask" };
    ImageBuf solve(ss);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const V3d n = normal(x, y);
            const float p[7] = { float(n.x), float(n.y), float(n.z), 0, 0, -1, 1 };
            proxy.setpixel(x, y, p, 7);
            const float s[5] = { 0.3f, 0.3f, 0.3f, 0, stroke(x, y) ? 1.0f : 0.0f };
            solve.setpixel(x, y, s, 5);
        }
    dfx::set_float_array(
        solve.specmod(), "dfx:Lenv", { float(l_env.x), float(l_env.y), float(l_env.z) });
    dfx::set_float_array(solve.specmod(), "dfx:Esun", { 3, 2, 1 });
    dfx::set_float_array(solve.specmod(), "dfx:sundir", { 0, 0.6f, 0.8f });
    solve.specmod().attribute("dfx:Cmodel", cmodel);
    return { dfx::Item::data(std::move(proxy), "proxy"),
        dfx::Item::data(std::move(solve), "solve") };
}

// Normals spread over the front hemisphere (a sphere seen from +Z).
V3d
sphere_normal(int x, int y, int w, int h)
{
    const double u = 2.0 * (x + 0.5) / w - 1.0, v = 1.0 - 2.0 * (y + 0.5) / h;
    const double r2 = std::min(u * u + v * v, 0.95);
    return V3d(u, v, std::sqrt(1.0 - r2)).normalized();
}

bool
run_op(const std::vector<dfx::Item>& inputs,
    std::initializer_list<std::pair<const char*, const char*>> values, dfx::OpContext& ctx,
    std::vector<dfx::Item>& out)
{
    static dfx::ShRescaleOp op;
    dfx::Params p(&op.decl());
    for (const auto& [k, v] : values) {
        std::string why;
        EXPECT_TRUE(p.set(k, v, &why)) << why;
    }
    return op.run(ctx, inputs, p, out);
}

dfx::Item
pano_item(ImageBuf buf)
{
    return dfx::Item::colour(std::move(buf), "lin_rec709", "panorama");
}

// The stroke set of the constant-sky tests: sphere normals, every third pixel, sky L.
std::pair<dfx::Item, dfx::Item>
sphere_strokes(const V3d& L)
{
    return proxy_and_solve(
        24, 16, [](int x, int y) { return sphere_normal(x, y, 24, 16); },
        [](int x, int y) { return (x + y) % 3 == 0; }, L);
}

TEST(ShRescaleOp, ConstantSkyGivesMuExactly)
{
    // Exact algebra: constant radiance K → E' = πK on every normal; with C_p = π,
    // μ = L_env / K (1e-5 relative: the SH constant term carries ~1e-7 rounding).
    const V3d K(2.0, 1.0, 0.5), L(0.2, 0.3, 0.6);
    auto [proxy, solve] = sphere_strokes(L);
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(
        run_op({ proxy, solve, pano_item(make_panorama(64, 32, [&](const V3d&) { return K; })) },
            {}, ctx, out))
        << ctx.error;
    std::vector<float> mu, sh9, esun;
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:mu", mu, 3));
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(mu[c], L[c] / K[c], 1e-5 * L[c] / K[c]);
    // The output is the panorama × μ, i.e. L_env everywhere.
    float px[3];
    out[0].image->getpixel(10, 5, px, 3);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(px[c], L[c], 1e-5 * L[c]);
    // dfx:sh9 describes the output map: L00 = L·2√π (the constant's coefficient).
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:sh9", sh9, 27));
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(sh9[c], L[c] * 2.0 * std::sqrt(dfx::k_pi), 1e-5);
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:Esun", esun, 3));
    EXPECT_EQ(esun[0], 3.0f);
    EXPECT_TRUE(ctx.warnings.empty());
}

TEST(ShRescaleOp, LuminanceMuKeepsThePanoramasColour)
{
    // Exact algebra: constant radiance K → E' = πK on every normal; with C_p = π and
    // mu=luminance, μ = Y(L_env) / Y(K) for all three channels (Y = Rec.709), so the
    // output is K·Y(L)/Y(K): L_env's luminance in K's colour.
    const V3d K(2.0, 1.0, 0.5), L(0.2, 0.3, 0.6);
    auto Y = [](const V3d& v) { return 0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z; };
    auto [proxy, solve] = sphere_strokes(L);
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(
        run_op({ proxy, solve, pano_item(make_panorama(64, 32, [&](const V3d&) { return K; })) },
            { { "mu", "luminance" } }, ctx, out))
        << ctx.error;
    std::vector<float> mu;
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:mu", mu, 3));
    const double want = Y(L) / Y(K);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(mu[c], want, 1e-5 * want);
    float px[3];
    out[0].image->getpixel(10, 5, px, 3);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(px[c], K[c] * want, 1e-5 * K[c] * want);
    EXPECT_TRUE(ctx.warnings.empty());

    // A sky of no luminance gives μ = 0 with its own warning; a black panorama is an error.
    auto [proxy0, solve0] = sphere_strokes(V3d(0));
    dfx::OpContext ctx0;
    ASSERT_TRUE(
        run_op({ proxy0, solve0, pano_item(make_panorama(64, 32, [&](const V3d&) { return K; })) },
            { { "mu", "luminance" } }, ctx0, out))
        << ctx0.error;
    ASSERT_EQ(ctx0.warnings.size(), 1u);
    EXPECT_NE(ctx0.warnings[0].find("L_env's luminance is 0"), std::string::npos);
    dfx::OpContext ctx1;
    EXPECT_FALSE(run_op(
        { proxy, solve, pano_item(make_panorama(64, 32, [&](const V3d&) { return V3d(0); })) },
        { { "mu", "luminance" } }, ctx1, out));
    EXPECT_NE(ctx1.error.find("no irradiance in luminance"), std::string::npos) << ctx1.error;
}

TEST(ShRescaleOp, SkydomeModelWithUpperHemisphereSky)
{
    // Closed form: a sky of radiance K above the horizon gives E' = K·π(1+n·up)/2,
    // which is exactly C_p(skydome)·K, so μ = L_env/K (1e-3: texel discretisation
    // of the step, as in UpperHemisphereSky).
    const double K = 4.0;
    const V3d L(0.1, 0.2, 0.4);
    auto [proxy, solve] = proxy_and_solve(
        24, 16, [](int x, int y) { return sphere_normal(x, y, 24, 16); },
        [](int, int) { return true; }, L, "skydome");
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(run_op({ proxy, solve,
                           pano_item(make_panorama(
                               256, 128, [&](const V3d& d) { return V3d(d.y > 0 ? K : 0.0); })) },
        {}, ctx, out))
        << ctx.error;
    std::vector<float> mu;
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:mu", mu, 3));
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(mu[c], L[c] / K, 1e-3 * L[c] / K);
    EXPECT_EQ(out[0].image->spec().get_string_attribute("dfx:Cmodel"), "skydome");
}

TEST(ShRescaleOp, ScaledPanoramaScalesMuInversely)
{
    // Exact algebra: E' is linear in the map, so μ(k·P) = μ(P)/k (1e-6 relative,
    // float rounding of the scaled texels).
    const ImageBuf sunset = read_sample("sunset");
    const double k = 7.5;
    ImageBuf scaled = OIIO::ImageBufAlgo::mul(sunset, float(k));
    auto [proxy, solve] = proxy_and_solve(
        20, 20, [](int x, int y) { return sphere_normal(x, y, 20, 20); },
        [](int x, int y) { return x % 2 == 0 && y % 2 == 0; }, V3d(0.3, 0.35, 0.5));
    std::vector<float> mu1, mu2;
    for (const ImageBuf* p : { &sunset, static_cast<const ImageBuf*>(&scaled) }) {
        dfx::OpContext ctx;
        std::vector<dfx::Item> out;
        ASSERT_TRUE(run_op({ proxy, solve, pano_item(*p) }, {}, ctx, out)) << ctx.error;
        ASSERT_TRUE(
            dfx::get_float_array(out[0].image->spec(), "dfx:mu", p == &sunset ? mu1 : mu2, 3));
    }
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(mu2[c], mu1[c] / k, 1e-6 * mu1[c] / k);
}

TEST(ShRescaleOp, YawRotatesAndZeroYawIsExactScaling)
{
    // A bright texel at the centre (+Z) is seen, after yaw = 90°, at
    // R_y(90°)·(+Z) = +X, i.e. s = 0.25 (latlong.h). Yaw 0 does not resample:
    // output = input × μ bit for bit (float multiply).
    const int W = 64, H = 32;
    ImageBuf pano(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::fill(pano, { 0.5f, 0.5f, 0.5f });
    const float hot[3] = { 100, 100, 100 };
    pano.setpixel(W / 2, H / 2, hot, 3);
    auto [proxy, solve] = proxy_and_solve(
        8, 8, [](int x, int y) { return sphere_normal(x, y, 8, 8); }, [](int, int) { return true; },
        V3d(1, 1, 1));
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(run_op({ proxy, solve, pano_item(pano) }, { { "yaw", "90" } }, ctx, out))
        << ctx.error;
    float px[3];
    out[0].image->getpixel(W / 4, H / 2, px, 3); // +X texel (exact 16-column shift)
    float base[3];
    out[0].image->getpixel(0, 0, base, 3);
    EXPECT_NEAR(px[0] / base[0], 200.0, 1e-3);
    out[0].image->getpixel(W / 2, H / 2, px, 3);
    EXPECT_NEAR(px[0] / base[0], 1.0, 1e-6);
    // Yaw 0: pixels are exactly input × μ.
    ASSERT_TRUE(run_op({ proxy, solve, pano_item(pano) }, {}, ctx, out)) << ctx.error;
    std::vector<float> mu;
    ASSERT_TRUE(dfx::get_float_array(out[0].image->spec(), "dfx:mu", mu, 3));
    for (int i = 0; i < H; ++i)
        for (int j = 0; j < W; ++j) {
            float in[3], o[3];
            pano.getpixel(j, i, in, 3);
            out[0].image->getpixel(j, i, o, 3);
            for (int c = 0; c < 3; ++c)
                ASSERT_EQ(o[c], in[c] * mu[c]);
        }
}

TEST(ShRescaleOp, ExcludingTheSunDisc)
{
    // A constant sky K plus a sun disc of radius 2° and radiance 2e4·K: with the
    // sun excluded (radius 4°, found as the brightest texel) μ is the constant
    // sky's L/K up to the sky inside the excluded disc (≤ ΔΩ/π = 0.5 %; tolerance
    // 1 %); without exclusion μ is far smaller.
    const double K = 1.0;
    const V3d L(0.5, 0.5, 0.5);
    const V3d sun = V3d(0.3, 0.7, 0.5).normalized();
    const double cos2 = std::cos(2.0 * dfx::k_pi / 180.0);
    ImageBuf pano = make_panorama(
        512, 256, [&](const V3d& d) { return V3d(d.dot(sun) > cos2 ? 2e4 * K : K); });
    EXPECT_GT(dfx::brightest_direction(pano).dot(sun), std::cos(0.02)); // 1.5 texels
    auto [proxy, solve] = proxy_and_solve(
        16, 16, [](int x, int y) { return sphere_normal(x, y, 16, 16); },
        [](int, int) { return true; }, L);
    std::vector<float> with, without;
    for (bool exclude : { true, false }) {
        dfx::OpContext ctx;
        std::vector<dfx::Item> out;
        ASSERT_TRUE(run_op({ proxy, solve, pano_item(pano) },
            { { "exclude_sun", exclude ? "1" : "0" }, { "sun_radius", "4" } }, ctx, out))
            << ctx.error;
        ASSERT_TRUE(
            dfx::get_float_array(out[0].image->spec(), "dfx:mu", exclude ? with : without, 3));
        // Excluded texels are in neither part: with the disc out, the constant
        // sky has no light; without it, the sun is split out as light(s).
        const int lights = out[0].image->spec().get_int_attribute("dfx:bright_lights", -1);
        if (exclude)
            EXPECT_EQ(lights, 0);
        else
            EXPECT_GT(lights, 0);
    }
    EXPECT_NEAR(with[0], L.x / K, 0.01 * L.x / K);
    EXPECT_LT(without[0], 0.7 * L.x / K);
}

TEST(ShRescaleOp, NoBrightSourceReproducesPureSh9Exactly)
{
    // A map without a texel above light_threshold × mean luminance (a constant
    // sky; an upper-hemisphere sky, contrast 2 < 5) extracts no light, so the
    // default split model gives bit for bit the pure 9-coefficient μ (lights=0).
    auto [proxy, solve] = proxy_and_solve(
        16, 16, [](int x, int y) { return sphere_normal(x, y, 16, 16); },
        [](int, int) { return true; }, V3d(0.2, 0.3, 0.5));
    const ImageBuf skies[] = { make_panorama(64, 32, [](const V3d&) { return V3d(2, 1, 0.5); }),
        make_panorama(256, 128, [](const V3d& d) { return V3d(d.y > 0 ? 3.0 : 0.0); }) };
    for (const ImageBuf& sky : skies) {
        std::vector<float> mu[2], sh9, residual;
        for (int lights = 0; lights < 2; ++lights) {
            dfx::OpContext ctx;
            std::vector<dfx::Item> out;
            ASSERT_TRUE(run_op(
                { proxy, solve, pano_item(sky) }, { { "lights", lights ? "1" : "0" } }, ctx, out))
                << ctx.error;
            const OIIO::ImageSpec& spec = out[0].image->spec();
            ASSERT_TRUE(dfx::get_float_array(spec, "dfx:mu", mu[lights], 3));
            EXPECT_EQ(spec.get_int_attribute("dfx:bright_lights", -1), 0);
            EXPECT_EQ(spec.get_int_attribute("dfx:bright_texels", -1), 0);
            EXPECT_EQ(spec.find_attribute("dfx:bright_light_dirs"), nullptr);
            ASSERT_TRUE(dfx::get_float_array(spec, "dfx:sh9", sh9, 27));
            ASSERT_TRUE(dfx::get_float_array(spec, "dfx:sh9_residual", residual, 27));
            EXPECT_EQ(sh9, residual);
        }
        EXPECT_EQ(mu[0], mu[1]);
    }
}

TEST(ShRescaleOp, SplitMetadataReproducesTheFit)
{
    // sunrise.exr (a real sun): the default split extracts lights. Oracles:
    //  - dfx:sh9 keeps its meaning (μ × the pure projection of the whole map) and
    //    dfx:sh9_residual / dfx:bright_light_* are μ × the split of sh_project,
    //    within float storage (1e-6 relative);
    //  - μ is the least-squares fit of C_p·L_env by the output's E': E' rebuilt
    //    from the metadata satisfies the normal equation Σ_p (E'_p − C_p L) E'_p
    //    = 0 per channel, to 1e-5 of Σ E'_p² (float metadata).
    const ImageBuf sunrise = read_sample("sunrise");
    const V3d L(0.3, 0.35, 0.5);
    const int w = 20, h = 20;
    auto [proxy, solve] = proxy_and_solve(
        w, h, [&](int x, int y) { return sphere_normal(x, y, w, h); },
        [](int x, int y) { return (x + y) % 2 == 0; }, L);
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(run_op({ proxy, solve, pano_item(sunrise) }, {}, ctx, out)) << ctx.error;
    const OIIO::ImageSpec& spec = out[0].image->spec();
    std::vector<float> mu, sh9, residual, dirs, power;
    ASSERT_TRUE(dfx::get_float_array(spec, "dfx:mu", mu, 3));
    ASSERT_TRUE(dfx::get_float_array(spec, "dfx:sh9", sh9, 27));
    ASSERT_TRUE(dfx::get_float_array(spec, "dfx:sh9_residual", residual, 27));
    const int n = spec.get_int_attribute("dfx:bright_lights", 0);
    ASSERT_GT(n, 0);
    ASSERT_TRUE(dfx::get_float_array(spec, "dfx:bright_light_dirs", dirs, 3 * n));
    ASSERT_TRUE(dfx::get_float_array(spec, "dfx:bright_light_power", power, 3 * n));

    dfx::ShProjection p;
    std::string why;
    ASSERT_TRUE(dfx::sh_project(sunrise, p, &why, V3d(0, 1, 0), 0, 0, default_extraction())) << why;
    ASSERT_EQ(size_t(n), p.lights.size());
    EXPECT_EQ(spec.get_int_attribute("dfx:bright_texels", 0), int(p.light_texels));
    dfx::Sh9 meta_residual;
    std::vector<dfx::DirectionalLight> meta_lights(n);
    for (int k = 0; k < 9; ++k)
        for (int c = 0; c < 3; ++c) {
            EXPECT_NEAR(
                sh9[k * 3 + c], mu[c] * p.coeffs[k][c], 1e-6 * std::abs(mu[c] * p.coeffs[0][c]));
            EXPECT_NEAR(residual[k * 3 + c], mu[c] * p.residual[k][c],
                1e-6 * std::abs(mu[c] * p.residual[0][c]));
            meta_residual[k][c] = residual[k * 3 + c];
        }
    for (int j = 0; j < n; ++j)
        for (int c = 0; c < 3; ++c) {
            meta_lights[j].dir[c] = dirs[j * 3 + c];
            meta_lights[j].power[c] = power[j * 3 + c];
            EXPECT_NEAR(power[j * 3 + c], mu[c] * p.lights[j].power[c],
                1e-6 * mu[c] * p.lights[j].power[c]);
        }
    double num[3] = {}, den[3] = {};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            if ((x + y) % 2)
                continue;
            const V3d e
                = dfx::split_irradiance(meta_residual, meta_lights, sphere_normal(x, y, w, h));
            for (int c = 0; c < 3; ++c)
                num[c] += (e[c] - dfx::k_pi * L[c]) * e[c], den[c] += e[c] * e[c];
        }
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(num[c], 0.0, 1e-5 * den[c]) << "channel " << c;
}

TEST(ShRescaleOp, BadInput)
{
    auto [proxy, solve] = proxy_and_solve(
        8, 8, [](int x, int y) { return sphere_normal(x, y, 8, 8); }, [](int, int) { return true; },
        V3d(0.2, 0.2, 0.2));
    const dfx::Item good_pano = pano_item(make_panorama(32, 16, [](const V3d&) { return V3d(1); }));
    auto expect_fail = [&](std::vector<dfx::Item> inputs, const char* expected) {
        dfx::OpContext ctx;
        std::vector<dfx::Item> out;
        EXPECT_FALSE(run_op(inputs, {}, ctx, out)) << expected;
        EXPECT_NE(ctx.error.find(expected), std::string::npos) << ctx.error;
        EXPECT_TRUE(out.empty());
    };
    // Not 2:1.
    expect_fail({ proxy, solve, pano_item(ImageBuf(OIIO::ImageSpec(30, 16, 3, OIIO::TypeFloat))) },
        "not a 2:1");
    // Mismatched proxy and solve sizes.
    auto [small_proxy, small_solve] = proxy_and_solve(
        4, 4, [](int, int) { return V3d(0, 0, 1); }, [](int, int) { return true; }, V3d(1));
    expect_fail({ small_proxy, solve, good_pano }, "size mismatch");
    // No strokes.
    auto [p0, no_strokes] = proxy_and_solve(
        8, 8, [](int, int) { return V3d(0, 0, 1); }, [](int, int) { return false; }, V3d(1));
    expect_fail({ p0, no_strokes, good_pano }, "no stroke pixels");
    // Missing dfx:Lenv.
    {
        dfx::Item s = solve;
        s.image = std::make_shared<ImageBuf>(*solve.image);
        s.image->specmod().erase_attribute("dfx:Lenv");
        expect_fail({ proxy, s, good_pano }, "dfx:Lenv");
    }
    // The split's parameters are range-checked (declared ranges in the OpDecl).
    {
        static dfx::ShRescaleOp op;
        dfx::Params p(&op.decl());
        std::string why;
        EXPECT_FALSE(p.set("light_threshold", "0.5", &why));
        EXPECT_NE(why.find("light_threshold"), std::string::npos) << why;
        EXPECT_FALSE(p.set("max_lights", "0", &why));
        EXPECT_FALSE(p.set("light_cluster", "-1", &why));
    }
    // Not a SOLVE image.
    expect_fail({ proxy, proxy, good_pano }, "stroke.mask");
    // A black panorama: μ undefined.
    expect_fail(
        { proxy, solve, pano_item(make_panorama(32, 16, [](const V3d&) { return V3d(0); })) },
        "no irradiance");

    // Strokes outside the proxy, NaN and non-unit normals: stated warnings.
    auto [odd_proxy, odd_solve] = proxy_and_solve(
        8, 8,
        [](int x, int y) {
            if (x == 0)
                return V3d(std::nan(""), 0, 1);
            if (x == 1)
                return V3d(0, 0, 2); // non-unit
            return sphere_normal(x, y, 8, 8);
        },
        [](int, int) { return true; }, V3d(0.2, 0.2, 0.2));
    {
        float zero_a[7] = { 0, 0, 1, 0, 0, -1, 0 };
        for (int y = 0; y < 8; ++y)
            odd_proxy.image->setpixel(7, y, zero_a, 7); // column 7 is off the proxy
    }
    // ... and NaN/Inf and negative texels in the panorama.
    ImageBuf bad_pano = make_panorama(32, 16, [](const V3d&) { return V3d(1); });
    const float nan_px[3] = { std::nanf(""), INFINITY, 1 }, neg_px[3] = { -0.5f, 1, 1 };
    bad_pano.setpixel(3, 3, nan_px, 3);
    bad_pano.setpixel(4, 4, neg_px, 3);
    dfx::OpContext ctx;
    std::vector<dfx::Item> out;
    ASSERT_TRUE(run_op({ odd_proxy, odd_solve, pano_item(bad_pano) }, {}, ctx, out)) << ctx.error;
    std::string all;
    for (const auto& w : ctx.warnings)
        all += w + "\n";
    EXPECT_NE(all.find("outside the proxy"), std::string::npos) << all;
    EXPECT_NE(all.find("NaN, infinite or zero proxy normals"), std::string::npos) << all;
    EXPECT_NE(all.find("non-unit"), std::string::npos) << all;
    EXPECT_NE(all.find("NaN/Inf texel"), std::string::npos) << all;
    EXPECT_NE(all.find("negative texel"), std::string::npos) << all;
    const auto stats = OIIO::ImageBufAlgo::computePixelStats(*out[0].image);
    for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(stats.nancount[c], 0u);
        EXPECT_EQ(stats.infcount[c], 0u);
        EXPECT_GE(stats.min[c], 0.0f);
    }
    // All strokes off the proxy: an error.
    auto [off_proxy, off_solve] = proxy_and_solve(
        4, 4, [](int, int) { return V3d(0, 0, 1); }, [](int, int) { return true; }, V3d(1));
    const float zero_a[7] = { 0, 0, 0, 0, 0, 0, 0 };
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x)
            off_proxy.image->setpixel(x, y, zero_a, 7);
    expect_fail({ off_proxy, off_solve, good_pano }, "no usable stroke pixel");
}

} // namespace
