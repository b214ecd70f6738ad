// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve on synthetic scenes made with paper eq. 1 (synthetic_scene.h):
// the oracle is the known E_sun, L_env, albedo and specular that made the photo.
#include <cmath>

#include <gtest/gtest.h>

#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

// Two materials: left half label 1, right half label 2, on every covered pixel.
int
halves(int x, int, const V3d&, const V3d& P)
{
    return P.x < 0 ? 1 : 2;
    (void)x;
}

struct Recovery {
    double worst_aE = 0, worst_aL = 0;  // max relative error of a·E, a·L (per pixel)
    double worst_mean_aE = 0, worst_mean_aL = 0;  // max over materials/channels, of means
};

Recovery
compare(const Scene& sc, const Truth& truth, const dfx::StrokeSolveResult& r)
{
    Recovery out;
    std::vector<std::array<double, 6>> sum_est(truth.albedo.size()), sum_true(truth.albedo.size());
    for (size_t p = 0; p < r.albedo.size(); ++p) {
        const int m = r.material[p];
        for (int c = 0; c < 3; ++c) {
            const double aE = r.albedo[p][c] * r.E_sun[c], aL = r.albedo[p][c] * r.L_env[c];
            const double tE = truth.albedo[m][c] * truth.E[c], tL = truth.albedo[m][c] * truth.L[c];
            out.worst_aE = std::max(out.worst_aE, std::abs(aE - tE) / tE);
            out.worst_aL = std::max(out.worst_aL, std::abs(aL - tL) / tL);
            sum_est[m][c] += aE, sum_est[m][3 + c] += aL;
            sum_true[m][c] += tE, sum_true[m][3 + c] += tL;
        }
    }
    for (size_t m = 1; m < sum_true.size(); ++m)
        for (int c = 0; c < 3; ++c) {
            if (sum_true[m][c] == 0)
                continue;
            out.worst_mean_aE = std::max(out.worst_mean_aE,
                                         std::abs(sum_est[m][c] - sum_true[m][c]) / sum_true[m][c]);
            out.worst_mean_aL = std::max(out.worst_mean_aL, std::abs(sum_est[m][3 + c] - sum_true[m][3 + c])
                                                                / sum_true[m][3 + c]);
        }
    (void)sc;
    return out;
}

dfx::StrokeSolveOptions
given_sun(const Truth& t)
{
    dfx::StrokeSolveOptions o;
    o.sundir = t.sundir;
    return o;
}

}  // namespace

TEST(StrokeSolveRecovery, SphereTwoMaterialsNoiseFree)
{
    Truth truth;
    truth.k = { 0, 0.04, 0.02 };
    Shape shape;
    const Scene sc = make_scene(shape, truth, halves);
    OIIO::ImageBuf dst;
    dfx::StrokeSolveResult r;
    std::string error;
    ASSERT_TRUE(dfx::stroke_solve(dst, sc.photo, sc.proxy, sc.strokes, given_sun(truth), r, error))
        << error;
    const Recovery rec = compare(sc, truth, r);
    for (auto& i : r.infos)
        std::printf("info: %s\n", i.c_str());
    for (auto& w : r.warnings)
        std::printf("warn: %s\n", w.c_str());
    std::printf("worst a*E %.3g a*L %.3g  mean a*E %.3g a*L %.3g  E/L ratio R: %.5g vs %.5g\n",
                rec.worst_aE, rec.worst_aL, rec.worst_mean_aE, rec.worst_mean_aL,
                r.E_sun[0] / r.L_env[0], truth.E[0] / truth.L[0]);
    EXPECT_LE(rec.worst_aE, 1e-3);
    EXPECT_LE(rec.worst_aL, 1e-3);
}
