// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve on a Cycles render with interreflection (several diffuse
// bounces), as a user runs it: the proxy made from the render's own Normal and
// Position passes (plugins/proxy/README.md, "Your own proxy"), a uniform world and
// a non-uniform sky panorama. The scene: a grey table (a finite plane, wholly in the
// frame, so the proxy holds every surface that lights another) and a red can standing
// on it (normals round the horizon and up: sun=auto is identifiable, which a lying
// cylinder on a plane is not: its normals and the plane's are all perpendicular to
// its axis). Render: scripts/blender/strokesolve_scene.py
// --bounces 8 --passes (run here headless, ~3 s each; not committed).
// Oracle (docs/design.md §11): a Cycles Sun of strength S and colour c gives
// E_sun = S·c; a uniform world of radiance L gives L_env = L. The panorama sky is
// L_c(el) = L0_c·(1 + g_c·(sin el − 2/3)) (el the elevation): its irradiance on an
// upward normal is π·L0 exactly (the cosine-weighted mean of sin el over the upper
// hemisphere is 2/3), so the uniform sky equivalent to it is L0 for a horizontal
// surface; vertical faces see a sky 0.25·g dimmer or brighter (it is a model error
// of the uniform-sky eq. 1 the solve has to live with).
// Bounds (the issue): E_sun, L_env per channel within 3 %; the cylinder/plane albedo
// ratio within 3 %; sun=auto within 1.5° and inside its reported 95 % radius, and
// the true lights inside the reported per-channel 95 % intervals. Cycles' noise at
// 64 spp is ~1 % per pixel, averaged over ~2000 stroke pixels.
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include "dfx_test_util.h"
#include "stroke_solve.h"
#include "synthetic_scene.h"

using namespace strokesolve_test;

namespace {

struct GiScene {
    int width = 160, height = 120;
    double hfov = 60.0, pitch = -30.0;
    V3d sun = V3d(-0.6, 0.65, -0.3).normalized();
    double sun_strength = 3.0;
    std::array<double, 3> sun_colour { 1.0, 0.9, 0.75 };
    std::array<double, 3> world { 0.18, 0.24, 0.34 };
    std::array<double, 3> gradient { -0.1, 0.0, 0.1 }; // g_c of the panorama
    double plane_y = -1.0;
    double plane_size_x = 1.4, plane_size_z = 1.6, plane_centre_z = -1.9; // a table in frame
    std::array<double, 3> plane_albedo { 0.5, 0.5, 0.5 };
    std::array<double, 3> cyl_albedo { 0.6, 0.35, 0.2 };
    V3d cyl_centre { 0.0, -0.7, -2.0 }; // a can standing on the table
    double cyl_radius = 0.22, cyl_half_length = 0.3;
};

std::string
csv(double a, double b, double c)
{
    char t[128];
    std::snprintf(t, sizeof(t), "%.9g,%.9g,%.9g", a, b, c);
    return t;
}

// The panorama L_c(el) = L0_c (1 + g_c (sin el − 2/3)), 256×128, one value per row
// (the row's mean elevation; below the horizon the value at el = 0, hidden by the
// ground plane anyway).
void
write_sky(const std::string& path, const GiScene& s)
{
    const int W = 256, H = 128;
    std::vector<float> px(size_t(W) * H * 3);
    for (int i = 0; i < H; ++i) {
        // Mean of sin(el) over the row (exact for the linear-in-sin profile).
        const double t0 = k_pi * i / H, t1 = k_pi * (i + 1) / H; // polar angles from +Y
        const double c0 = std::cos(t0), c1 = std::cos(t1);
        const double mean_sin_el = std::max(0.0, 0.5 * (c0 + c1));
        for (int j = 0; j < W; ++j)
            for (int c = 0; c < 3; ++c)
                px[(size_t(i) * W + j) * 3 + c]
                    = float(s.world[c] * (1.0 + s.gradient[c] * (mean_sin_el - 2.0 / 3.0)));
    }
    OIIO::ImageBuf buf(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    buf.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, px.data());
    ASSERT_TRUE(buf.write(path)) << buf.geterror();
}

struct Rendered {
    OIIO::ImageBuf photo, proxy;
};

// Render, then the PROXY from the passes: Blender (x, y, z) → DropletFX (x, z, −y)
// (docs/design.md §11), the camera at the origin; normals renormalised (the pixel
// filter averages them at edges), A = 1 where the render hit a surface.
bool
render(const GiScene& s, const std::string& blender, const std::string& exr, const std::string& sky,
    Rendered& out)
{
    char opts[512];
    std::snprintf(opts, sizeof(opts),
        " --width %d --height %d --hfov %.9g --pitch %.9g --samples 64 --bounces %s --passes"
        " --cyl-vertical"
        " --sun-strength %.9g --plane-y %.9g --plane-size %.9g %.9g --plane-centre-z %.9g"
        " --cyl-radius %.9g --cyl-half-length %.9g",
        s.width, s.height, s.hfov, s.pitch, "8", s.sun_strength, s.plane_y, s.plane_size_x,
        s.plane_size_z, s.plane_centre_z, s.cyl_radius, s.cyl_half_length);
    const std::string command = blender
        + " -b --factory-startup -noaudio --python-exit-code 1 --python " + DFX_SOURCE_DIR
        + "/scripts/blender/strokesolve_scene.py -- --out " + exr + opts
        + " --sun=" + csv(s.sun.x, s.sun.y, s.sun.z) + " --sun-colour "
        + csv(s.sun_colour[0], s.sun_colour[1], s.sun_colour[2]) + " --world "
        + csv(s.world[0], s.world[1], s.world[2]) + " --plane-albedo "
        + csv(s.plane_albedo[0], s.plane_albedo[1], s.plane_albedo[2]) + " --cyl-albedo "
        + csv(s.cyl_albedo[0], s.cyl_albedo[1], s.cyl_albedo[2])
        + " --cyl-centre=" + csv(s.cyl_centre.x, s.cyl_centre.y, s.cyl_centre.z)
        + (sky.empty() ? "" : " --sky " + sky);
    const auto result = dfx_test::run_command(command);
    EXPECT_EQ(result.exit_code, 0) << result.output;
    OIIO::ImageBuf r(exr);
    if (!r.read(0, 0, true, OIIO::TypeFloat))
        return false;
    const OIIO::ImageSpec& spec = r.spec();
    auto ch = [&](const char* name) { return spec.channelindex(std::string("ViewLayer.") + name); };
    const int cr = ch("Combined.R"), cn = ch("Normal.X"), cp = ch("Position.X");
    EXPECT_GE(cr, 0);
    EXPECT_GE(cn, 0);
    EXPECT_GE(cp, 0);
    if (cr < 0 || cn < 0 || cp < 0)
        return false;
    const int W = spec.width, H = spec.height;
    std::vector<float> all(size_t(W) * H * spec.nchannels);
    r.get_pixels(OIIO::ROI::All(), OIIO::TypeFloat, all.data());
    std::vector<float> photo(size_t(W) * H * 3), proxy(size_t(W) * H * 7, 0.0f);
    for (size_t i = 0; i < size_t(W) * H; ++i) {
        const float* q = &all[i * spec.nchannels];
        for (int c = 0; c < 3; ++c)
            photo[i * 3 + c] = q[cr + c];
        const V3d nb(q[cn], q[cn + 1], q[cn + 2]), pb(q[cp], q[cp + 1], q[cp + 2]);
        const V3d n(nb.x, nb.z, -nb.y), P(pb.x, pb.z, -pb.y);
        if (n.length() < 0.5)
            continue; // nothing hit
        const V3d u = n.normalized();
        for (int k = 0; k < 3; ++k)
            proxy[i * 7 + k] = float(u[k]), proxy[i * 7 + 3 + k] = float(P[k]);
        proxy[i * 7 + 6] = 1.0f;
    }
    out.photo.reset(OIIO::ImageSpec(W, H, 3, OIIO::TypeFloat));
    out.photo.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, photo.data());
    OIIO::ImageSpec xs(W, H, 7, OIIO::TypeFloat);
    xs.channelnames = { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" };
    out.proxy.reset(xs);
    out.proxy.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, proxy.data());
    return true;
}

// Strokes: the ground (label 1) in front of the can's axis and its sun shadow (label
// 129), the can's side (label 2), told apart on the proxy itself (normal up at the
// table's height, or horizontal), interior pixels only (the 3×3 neighbourhood of the
// same class); the shadow from the analytic can (the ray towards the sun meets it).
OIIO::ImageBuf
strokes_for(const GiScene& s, const OIIO::ImageBuf& proxy, int& n_plane, int& n_shadow, int& n_cyl)
{
    const int W = s.width, H = s.height;
    std::vector<float> pr(size_t(W) * H * 7);
    proxy.get_pixels(OIIO::ROI::All(), OIIO::TypeFloat, pr.data());
    auto in_shadow = [&](const V3d& P) {
        // P + t·l against the can x² + z² = r² (about its axis), plane_y ≤ y ≤ top.
        const double dx = P.x - s.cyl_centre.x, dz = P.z - s.cyl_centre.z;
        const double a = s.sun.x * s.sun.x + s.sun.z * s.sun.z, b = dx * s.sun.x + dz * s.sun.z;
        const double c = dx * dx + dz * dz - s.cyl_radius * s.cyl_radius, disc = b * b - a * c;
        if (disc < 0 || a <= 0)
            return false;
        for (double t : { (-b - std::sqrt(disc)) / a, (-b + std::sqrt(disc)) / a }) {
            const double y = P.y + t * s.sun.y;
            if (t > 0 && y <= s.cyl_centre.y + s.cyl_half_length)
                return true;
        }
        return false;
    };
    auto classify = [&](int x, int y) {
        if (x < 0 || y < 0 || x >= W || y >= H)
            return -1;
        const float* q = &pr[(size_t(y) * W + x) * 7];
        if (!(q[6] > 0))
            return -1;
        const V3d n(q[0], q[1], q[2]), P(q[3], q[4], q[5]);
        if (std::abs(n.y) < 1e-3)
            return 2;
        if (n.y < 0.999 || std::abs(P.y - s.plane_y) > 1e-3 || P.z < s.cyl_centre.z)
            return -1; // the can's top, or ground behind it (it sees the can's hidden back)
        return in_shadow(P) ? 129 : 1;
    };
    std::vector<float> st(size_t(W) * H, 0.0f);
    n_plane = n_shadow = n_cyl = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const int c = classify(x, y);
            if (c < 0)
                continue;
            bool interior = true;
            for (int dy = -1; dy <= 1; ++dy)
                for (int dx = -1; dx <= 1; ++dx)
                    interior = interior && classify(x + dx, y + dy) == c;
            if (!interior)
                continue;
            st[size_t(y) * W + x] = float(c / 255.0);
            n_plane += c == 1, n_shadow += c == 129, n_cyl += c == 2;
        }
    OIIO::ImageBuf buf(OIIO::ImageSpec(W, H, 1, OIIO::TypeFloat));
    buf.set_pixels(OIIO::ROI::All(), OIIO::TypeFloat, st.data());
    return buf;
}

double
angle_deg(const V3d& a, const V3d& b)
{
    return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / k_pi;
}

void
check_scene(const GiScene& s, const std::string& blender, bool panorama)
{
    dfx_test::TempDir tmp;
    std::string sky;
    if (panorama) {
        sky = tmp.file("sky.exr");
        write_sky(sky, s);
    }
    Rendered rd;
    ASSERT_TRUE(render(s, blender, tmp.file("render.exr"), sky, rd));
    int n_plane, n_shadow, n_cyl;
    const OIIO::ImageBuf strokes = strokes_for(s, rd.proxy, n_plane, n_shadow, n_cyl);
    ASSERT_GT(n_plane, 300);
    ASSERT_GT(n_shadow, 100);
    ASSERT_GT(n_cyl, 300);
    const char* name = panorama ? "panorama sky" : "uniform sky";

    // Sun given, the plane's albedo as the gauge: the lights in absolute units.
    dfx::StrokeSolveSettings o;
    o.sundir = s.sun;
    o.gauge = dfx::GaugeMode::Region;
    o.gauge_label = 1;
    o.known_albedo = s.plane_albedo;
    o.specular = false;
    dfx::StrokeSolveResult r;
    ASSERT_TRUE(dfx::stroke_solve(r, rd.photo, rd.proxy, strokes, o)) << r.geterror();
    EXPECT_TRUE(r.interreflection_used);
    std::array<double, 3> mean[3] {};
    int count[3] = { 0, 0, 0 };
    for (size_t p = 0; p < r.albedo.size(); ++p) {
        const int m = r.material[p];
        ++count[m];
        for (int c = 0; c < 3; ++c)
            mean[m][c] += r.albedo[p][c];
    }
    double worst_E = 0, worst_L = 0, worst_ratio = 0;
    for (int c = 0; c < 3; ++c) {
        const double E = s.sun_strength * s.sun_colour[c], L = s.world[c];
        const double ratio = (mean[2][c] / count[2]) / (mean[1][c] / count[1]);
        const double ratio_true = s.cyl_albedo[c] / s.plane_albedo[c];
        worst_E = std::max(worst_E, std::abs(r.E_sun[c] / E - 1));
        worst_L = std::max(worst_L, std::abs(r.L_env[c] / L - 1));
        worst_ratio = std::max(worst_ratio, std::abs(ratio / ratio_true - 1));
        EXPECT_NEAR(r.E_sun[c], E, 0.03 * E) << name << " E_sun channel " << c;
        EXPECT_NEAR(r.L_env[c], L, 0.03 * L) << name << " L_env channel " << c;
        EXPECT_NEAR(ratio, ratio_true, 0.03 * ratio_true) << name << " albedo ratio " << c;
        std::printf("%s channel %d: E_sun %.4f (true %.4f, %+.2f%%, 95%% interval %.4f..%.4f), "
                    "L_env %.4f (true %.4f, %+.2f%%, interval %.4f..%.4f), albedo ratio %.4f "
                    "(true %.4f, %+.2f%%)\n",
            name, c, r.E_sun[c], E, 100 * (r.E_sun[c] / E - 1), r.E_low[c], r.E_high[c], r.L_env[c],
            L, 100 * (r.L_env[c] / L - 1), r.L_low[c], r.L_high[c], ratio, ratio_true,
            100 * (ratio / ratio_true - 1));
        EXPECT_LE(r.E_low[c], E) << name << " E_sun interval, channel " << c;
        EXPECT_GE(r.E_high[c], E) << name << " E_sun interval, channel " << c;
        EXPECT_LE(r.L_low[c], L) << name << " L_env interval, channel " << c;
        EXPECT_GE(r.L_high[c], L) << name << " L_env interval, channel " << c;
    }
    std::printf("%s: max errors E_sun %.2f%%, L_env %.2f%%, albedo ratio %.2f%% (%d plane, %d "
                "shadow, %d cylinder stroke pixels; %d iterations)\n",
        name, 100 * worst_E, 100 * worst_L, 100 * worst_ratio, n_plane, n_shadow, n_cyl,
        r.iterations);

    // sun=auto: within 1.5° and inside the reported 95 % radius.
    dfx::StrokeSolveSettings a = o;
    a.sundir.reset();
    a.sun = dfx::SunMode::Auto;
    dfx::StrokeSolveResult ra;
    ASSERT_TRUE(dfx::stroke_solve(ra, rd.photo, rd.proxy, strokes, a)) << ra.geterror();
    const double err = angle_deg(ra.sundir, s.sun);
    std::printf("%s sun=auto: error %.3f deg, reported 95%% radius %.3f deg (curvature %.3f, "
                "bootstrap %.3f)\n",
        name, err, ra.sun_uncertainty_degrees, ra.sun_uncertainty_curvature,
        ra.sun_uncertainty_bootstrap);
    EXPECT_LE(err, 1.5) << name;
    EXPECT_LE(err, ra.sun_uncertainty_degrees) << name;
}

} // namespace

TEST(StrokeSolveCyclesGi, UniformSkyWithInterreflection)
{
    DFX_REQUIRE_BLENDER(blender);
    check_scene(GiScene {}, blender, false);
}

TEST(StrokeSolveCyclesGi, PanoramaSkyWithInterreflection)
{
    DFX_REQUIRE_BLENDER(blender);
    check_scene(GiScene {}, blender, true);
}
