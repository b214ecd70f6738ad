// SPDX-License-Identifier: Apache-2.0
// SHRescale tests. Oracles, each named at its test:
//  - closed forms: a constant panorama gives E = πL; an upper-hemisphere sky
//    gives π(1 + n·up)/2 (exact for the 9-term expansion, tech-research §1.4);
//    a panorama equal to one basis function projects to that unit coefficient;
//  - published data: Ramamoorthi–Hanrahan's Grace Cathedral coefficients and
//    the golden irradiances derived from them (tech-research §1.5);
//  - brute force: cosine-weighted sums over every texel of the real sample
//    panoramas for a Fibonacci sphere of normals;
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
        const V3d e = dfx::sh_irradiance(c, n);
        for (int ch = 0; ch < 3; ++ch)
            EXPECT_NEAR(e[ch], dfx::k_pi * L[ch], 1e-4 * dfx::k_pi * L[ch]);
    }
}

TEST(ShRescale, UpperHemisphereSky)
{
    // Closed form: a sky of radiance 1 above the horizon (+Y up) gives
    // E(n) = π(1 + n·up)/2; the 9-term expansion of this map is exact (the step
    // has no even bands above 0 and A_l = 0 for odd l > 1), so 1e-3 absolute
    // bounds only the texel discretisation (tech-research measured 1.7e-4).
    const dfx::Sh9 c
        = project(make_panorama(256, 128, [](const V3d& d) { return V3d(d.y > 0 ? 1.0 : 0.0); }));
    double worst = 0;
    for (const V3d& n : fibonacci_sphere(200))
        worst
            = std::max(worst, std::abs(dfx::sh_irradiance(c, n).x - dfx::k_pi * (1.0 + n.y) / 2.0));
    EXPECT_LE(worst, 1e-3);
}

TEST(ShRescale, BasisFunctionsProjectToUnitCoefficients)
{
    // Orthonormality: the map Y_k(ω) projects to coefficient k = 1, others 0.
    // Tolerance 2e-3 from the 128×64 texel quadrature.
    for (int k = 0; k < 9; ++k) {
        const dfx::Sh9 c = project(
            make_panorama(128, 64, [k](const V3d& d) { return V3d(dfx::sh_basis(d)[k]); }));
        for (int m = 0; m < 9; ++m)
            EXPECT_NEAR(c[m].x, m == k ? 1.0 : 0.0, 2e-3) << "k=" << k << " m=" << m;
    }
}

TEST(ShRescale, GraceCathedralGoldenIrradiance)
{
    // Published coefficients (prefilter.c output, tech-research §1.5) and the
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
        const V3d e = dfx::sh_irradiance(c, g.n);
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

TEST(ShRescale, AgreesWithBruteForceOnRealPanoramas)
{
    // Brute force over every texel of each sample panorama (512×256, a box
    // average of the 1024×512 file, to keep the test fast) for 200 Fibonacci
    // normals, Rec.709 luminance:
    //  (a) with the order-2 kernel K2(x) = 1/4 + x/2 + (5/32)(3x² − 1) (the
    //      clamped cosine truncated to l ≤ 2: Σ A_l (2l+1)/(4π) P_l), the SH
    //      closed form must agree exactly: 1e-4 of the mean irradiance
    //      (texel quadrature only) — this checks projection + eq. 13 on real maps;
    //  (b) with the true clamped cosine max(x, 0) we report the SH error, and
    //      assert the rigorous bound |E2 − E| ≤ max|K2 − max(x,0)|·Φ = (3/32)·Φ,
    //      Φ = ∫L dω (= 4·mean E), on the SH value before clamping at 0;
    //  (c) the same with the sun disc (5° around the brightest texel) left out of
    //      map and brute force alike, which is what SHRescale fits with
    //      exclude_sun: printed, see the README for the figures.
    // The issue's target (mean relative error ≤ 3 %) holds for some maps only:
    // order-2 SH cannot follow a sun's hard terminator (R&H's ~1 % is for
    // low-contrast probes); the measured figures are printed and in the README.
    const std::vector<V3d> normals = fibonacci_sphere(200);
    for (const char* name :
        { "city", "courtyard", "forest", "interior", "night", "studio", "sunrise", "sunset" }) {
        const ImageBuf full = read_sample(name);
        ImageBuf pano
            = OIIO::ImageBufAlgo::resize(full, "box", 0, OIIO::ROI(0, 512, 0, 256, 0, 1, 0, 3));
        const int W = 512, H = 256;
        const V3d sun = dfx::brightest_direction(pano);
        const double cos_sun = std::cos(5.0 * dfx::k_pi / 180.0);
        for (bool exclude : { false, true }) {
            const dfx::Sh9 c
                = exclude ? project(pano, sun, 5.0 * dfx::k_pi / 180.0) : project(pano);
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
            double sum_rel = 0, max_rel = 0, sum_abs = 0, sum_e = 0, worst_k2 = 0, worst_bound = 0;
            for (const V3d& n : normals) {
                double brute = 0, brute_k2 = 0;
                for (size_t t = 0; t < dirs.size(); ++t) {
                    const double x = n.dot(dirs[t]);
                    brute += lum[t] * std::max(0.0, x);
                    brute_k2 += lum[t] * (0.25 + 0.5 * x + (5.0 / 32.0) * (3.0 * x * x - 1.0));
                }
                const V3d e = dfx::sh_irradiance(c, n);
                const double sh_raw = 0.2126 * e.x + 0.7152 * e.y + 0.0722 * e.z;
                const double sh = std::max(0.0, sh_raw);
                worst_k2 = std::max(worst_k2, std::abs(sh_raw - brute_k2));
                worst_bound = std::max(worst_bound, std::abs(sh_raw - brute));
                const double rel = std::abs(sh - brute) / brute;
                sum_rel += rel;
                max_rel = std::max(max_rel, rel);
                sum_abs += std::abs(sh - brute);
                sum_e += brute;
            }
            const double mean_e = sum_e / normals.size();
            EXPECT_LE(worst_k2, 1e-4 * mean_e) << name;
            EXPECT_LE(worst_bound, (3.0 / 32.0) * flux * (1.0 + 1e-6)) << name;
            std::printf("SH vs brute force, %-9s%s: mean relative error %5.2f %%, max %6.2f %%, "
                        "mean |dE| / mean E %5.2f %%\n",
                name, exclude ? " (sun disc excluded)" : "                    ",
                100 * sum_rel / normals.size(), 100 * max_rel, 100 * sum_abs / sum_e);
        }
    }
}

TEST(ShRescale, MappingMatchesDesignAndOiioTextureSystem)
{
    // DESIGN.md §2: +X at s = 0.25, +Z at the centre, +Y on row 0.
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
    // texel centres at (j + ½)/W, which is DESIGN.md's convention.
    const std::string path = OIIO::Filesystem::temp_directory_path() + "/dfx_shrescale_env_"
        + std::to_string(::getpid()) + ".exr";
    ASSERT_TRUE(pano.write(path));
    OIIO::TextureSystem* ts = OIIO::TextureSystem::create(false);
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
    OIIO::TextureSystem::destroy(ts);
    OIIO::Filesystem::remove(path);
}

TEST(ShRescale, ProjectionIsDeterministicAcrossThreads)
{
    const ImageBuf pano = read_sample("courtyard");
    const dfx::Sh9 a = project(pano, V3d(0, 1, 0), 0, 1), b = project(pano, V3d(0, 1, 0), 0, 2);
    for (int k = 0; k < 9; ++k)
        EXPECT_EQ(a[k], b[k]);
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

TEST(ShRescaleOp, ConstantSkyGivesMuExactly)
{
    // Exact algebra: constant radiance K → E' = πK on every normal; with C_p = π,
    // μ = L_env / K (1e-5 relative: the SH constant term carries ~1e-7 rounding).
    const V3d K(2.0, 1.0, 0.5), L(0.2, 0.3, 0.6);
    auto [proxy, solve] = proxy_and_solve(
        24, 16, [](int x, int y) { return sphere_normal(x, y, 24, 16); },
        [](int x, int y) { return (x + y) % 3 == 0; }, L);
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
    }
    EXPECT_NEAR(with[0], L.x / K, 0.01 * L.x / K);
    EXPECT_LT(without[0], 0.7 * L.x / K);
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
