// SPDX-License-Identifier: Apache-2.0
// MaterialStrokeSolve: the solve, step by step (docs/design.md §6). Each
// step is a function of what the previous ones found; stroke_solve() at the
// end runs them in order.
#include "stroke_solve.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>

#include <Eigen/Dense>
#include <OpenImageIO/imagebufalgo.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <dfx/camera.h>
#include <dfx/constants.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>
#include <dfx/parallel.h>
#include <dfx/sampling.h>
#include <dfx/sh9.h>
#include <dfx/shading.h>
#include <dfx/sky_visibility.h>

#include "photo_env.h"

#include "light_lsq.h"
#include "material_qp.h"
#include "sun_search.h"

using Imath::V3d;
using OIIO::ImageBuf;

namespace dfx {

namespace {

// Rec. 709 luminance weights, for the gauge's mean albedo.
constexpr const double (&k_luma)[3] = k_rec709_luminance;

double
luminance(const std::array<double, 3>& v)
{
    return k_luma[0] * v[0] + k_luma[1] * v[1] + k_luma[2] * v[2];
}

// The `sky` modifier's value, as typed (messages and dfx:sky).
const char*
sky_name(SkyColour sky)
{
    return sky == SkyColour::Order       ? "order"
        : sky == SkyColour::Surroundings ? "surroundings"
                                         : "colour";
}

std::string format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string
format(const char* fmt, ...)
{
    char buffer[1024];
    va_list args;
    va_start(args, fmt);
    std::vsnprintf(buffer, sizeof(buffer), fmt, args);
    va_end(args);
    return buffer;
}

std::string
rgb(const std::array<double, 3>& v)
{
    return format("(%.6g, %.6g, %.6g)", v[0], v[1], v[2]);
}

// All channels of an image as float, row-major.
std::vector<float>
read_all(const ImageBuf& buf)
{
    const OIIO::ImageSpec& s = buf.spec();
    std::vector<float> out(size_t(s.width) * s.height * s.nchannels);
    buf.get_pixels(buf.roi(), OIIO::TypeFloat, out.data());
    return out;
}

bool
fail(StrokeSolveResult& r, std::string why)
{
    r.error(std::move(why));
    return false;
}

} // namespace

// ---------------------------------------------------------------------------
// Small public pieces
// ---------------------------------------------------------------------------

const ParamTable<StrokeSolveSettings>&
stroke_solve_params()
{
    using S = StrokeSolveSettings;
    static const auto table
        = ParamTable<S>()
              .add("sun", &S::sun, { { "auto", SunMode::Auto }, { "fixed", SunMode::Fixed } },
                  "auto: estimate the sun direction from the strokes (used when no sundir=, "
                  "sun_azimuth=/sun_elevation= or dfx:sundir metadata is given); fixed: "
                  "require one of those (default: a given direction, else dfx:sundir, else auto)")
              .add("sundir", &S::sundir,
                  "sun direction x,y,z (world, unit or not, towards the sun; +Y up)")
              .add("sun_azimuth", &S::sun_azimuth,
                  "sun azimuth in degrees, from -Z (camera forward) towards +X; needs "
                  "sun_elevation",
                  -360, 360)
              .add("sun_elevation", &S::sun_elevation, "sun elevation above the horizon in degrees",
                  -90, 90)
              .add("alpha", &S::alpha, "specular exponent (paper: 1)", 0, 1e4)
              .add("gamma1", &S::gamma1, "eq. 3 weight of the albedo smoothness", 0, 1e6)
              .add("gamma2", &S::gamma2, "eq. 3 weight of |a_i - a_(i-1)|^2", 0, 1e6)
              .add("gamma3", &S::gamma3, "eq. 3 weight of the specular smoothness", 0, 1e6)
              .add("s", &S::s, "m_p = 1 - 1/(1 + exp(-s(|grad I|^2 - c)))", 0, 1e4)
              .add("c", &S::c, "m_p offset (see s)")
              .add("threshold", &S::threshold,
                  "T: stop when |dE|^2 + |dL|^2 <= T (E, L in linear pixel units)", 0, 1e6)
              .add("max_iterations", &S::max_iterations,
                  "cap of Algorithm 1 (0: initialisation only)", 0, 100000)
              .add("Cmodel", &S::Cmodel,
                  { { "visibility", SkyModel::Visibility }, { "hemisphere", SkyModel::Hemisphere },
                      { "skydome", SkyModel::Skydome } },
                  "C_p: visibility = pi*V_p, V_p the cosine-weighted open-sky fraction from rays "
                  "against the proxy; hemisphere = pi (unoccluded); skydome = pi(1 + n.up)/2")
              .add("interreflection", &S::interreflection,
                  { { "auto", Interreflection::Auto }, { "on", Interreflection::On },
                      { "off", Interreflection::Off } },
                  "light the proxy's surfaces send each other (gathered from the photo by the "
                  "same rays); auto: on with Cmodel=visibility when a ray meets the proxy")
              .add("visibility_rays", &S::visibility_rays,
                  "cosine-weighted rays per stroke pixel for V_p and the interreflection", 1, 4096)
              .add("texture_rays", &S::texture_rays,
                  "rays per other proxy pixel (the albedo texture's sky.V and bounce)", 1, 4096)
              .add("specular", &S::specular, "0: no specular term (k = 0 everywhere)")
              .add("bootstrap", &S::bootstrap,
                  "resamples of stroke blocks for the 95% intervals of the sun direction, "
                  "E_sun and L_env (0: none)",
                  0, 10000)
              .add("bootstrap_block", &S::bootstrap_block,
                  "block size in pixels of the bootstrap over strokes", 1, 4096)
              .add("specular_colour", &S::specular_colour,
                  { { "sun", SpecularColour::Sun }, { "free", SpecularColour::Free } },
                  "sun: highlights have the sun's colour, S = E_sun (paper); free: solve "
                  "the highlight colour S with the lights (dfx:specular_colour)")
              .add("sky", &S::sky,
                  { { "order", SkyColour::Order }, { "surroundings", SkyColour::Surroundings },
                      { "colour", SkyColour::Given } },
                  "the sky's colour: order = solved, bluer than the sun (L_R <= L_G <= L_B, the "
                  "paper); surroundings = that of the light the photo's own surroundings "
                  "(--photoenv's panorama) send the strokes; colour = sky_colour. The last two "
                  "solve only the sky's brightness and fix the white balance with it (the gauge "
                  "keeps the mean albedo's luminance)")
              .add("sky_colour", &S::sky_colour, "sky=colour: the sky's colour r,g,b (any scale)",
                  1e-9, 1e9)
              .add("gauge", &S::gauge,
                  { { "mean_albedo", GaugeMode::MeanAlbedo }, { "region", GaugeMode::Region } },
                  "mean_albedo: white-balanced light on the mean stroke normal and mean "
                  "stroke albedo = mean_albedo; region: stroke label gauge_label has "
                  "albedo known_albedo")
              .add("mean_albedo", &S::mean_albedo,
                  "gauge=mean_albedo: mean stroke albedo (luminance)", 1e-6, 1)
              .add("gauge_label", &S::gauge_label,
                  "gauge=region: the material label whose albedo is known", 1, 127)
              .add("known_albedo", &S::known_albedo, "gauge=region: albedo r,g,b of gauge_label",
                  1e-6, 1)
              .add("sun_fraction", &S::sun_fraction,
                  "prior sun share of the irradiance on the mean normal, used only when sun and "
                  "sky are not separable (flat strokes, no shadow strokes)",
                  0.01, 0.99)
              .add("min_separability", &S::min_separability,
                  "below this sin^2 angle between the sun and sky columns the prior is used", 0, 1);
    return table;
}

void
decode_stroke_label(float value, int& material, bool& shadow)
{
    material = 0;
    shadow = false;
    if (!std::isfinite(value))
        return;
    const long label = std::lround(double(value) * 255.0);
    if (label <= 0 || label > 255 || label == 128)
        return;
    if (label > 128) {
        material = int(label - 128);
        shadow = true;
    } else {
        material = int(label);
    }
}

V3d
sun_direction_from_angles(double azimuth_degrees, double elevation_degrees)
{
    const double az = azimuth_degrees * k_pi / 180.0, el = elevation_degrees * k_pi / 180.0;
    return V3d(std::cos(el) * std::sin(az), std::sin(el), -std::cos(el) * std::cos(az));
}

bool
resolve_sun(StrokeSolveResult& r, const StrokeSolveSettings& o, const OIIO::ImageSpec& proxy,
    SunChoice& sun)
{
    // Explicit sundir > explicit azimuth/elevation > explicit sun=auto > metadata > auto.
    const bool explicit_auto = o.sun && *o.sun == SunMode::Auto;
    const bool want_fixed = o.sun && *o.sun == SunMode::Fixed;
    const bool has_angles = o.sun_azimuth || o.sun_elevation;
    if (o.sundir && has_angles)
        return fail(r, "give either sundir= or sun_azimuth=/sun_elevation=, not both");
    if (explicit_auto && (o.sundir || has_angles))
        return fail(r,
            "sun=auto conflicts with an explicit sundir= or sun_azimuth=/"
            "sun_elevation=");
    std::vector<float> metadata_sun;
    const bool has_metadata_sun = get_float_array(proxy, "dfx:sundir", metadata_sun, 3);
    sun = SunChoice();
    if (o.sundir) {
        sun.direction = *o.sundir;
    } else if (has_angles) {
        if (!o.sun_elevation || !o.sun_azimuth)
            return fail(r, "sun_azimuth= and sun_elevation= must be given together");
        sun.direction = sun_direction_from_angles(*o.sun_azimuth, *o.sun_elevation);
    } else if (!explicit_auto && has_metadata_sun) {
        sun.direction = V3d(metadata_sun[0], metadata_sun[1], metadata_sun[2]);
        r.info("sun direction from the proxy's dfx:sundir metadata");
    } else if (want_fixed) {
        return fail(r,
            "sun=fixed needs sundir=x,y,z or sun_azimuth=/sun_elevation= (or "
            "dfx:sundir metadata on the proxy)");
    } else {
        sun.automatic = true;
    }
    return true;
}

namespace {

// ---------------------------------------------------------------------------
// Step 1: the inputs
// ---------------------------------------------------------------------------

// The three images as float arrays, and the PROXY channels.
struct SolveInputs {
    int W = 0, H = 0;
    int pc = 0, xc = 0, sc = 0; // channels of photo, proxy, strokes
    std::array<int, 7> proxy_channel {};
    std::vector<float> photo_px, proxy_px, stroke_px;

    float photo_at(int x, int y, int c) const { return photo_px[(size_t(y) * W + x) * pc + c]; }
    float proxy_at(int x, int y, int k) const
    {
        return proxy_px[(size_t(y) * W + x) * xc + proxy_channel[k]];
    }
    float stroke_at(int x, int y) const { return stroke_px[(size_t(y) * W + x) * sc]; }
};

bool
read_inputs(StrokeSolveResult& r, const ImageBuf& photo, const ImageBuf& proxy,
    const ImageBuf& strokes, const StrokeSolveSettings& o, const SunChoice& sun, SolveInputs& in)
{
    const ImageBuf* images[3] = { &photo, &proxy, &strokes };
    const char* roles[3] = { "photo", "proxy", "strokes" };
    for (int i = 0; i < 3; ++i)
        if (!images[i]->initialized() || images[i]->spec().width <= 0
            || images[i]->spec().height <= 0 || images[i]->spec().nchannels < 1)
            return fail(r, format("input %s is empty", roles[i]));
    const int W = photo.spec().width, H = photo.spec().height;
    for (int i = 1; i < 3; ++i)
        if (images[i]->spec().width != W || images[i]->spec().height != H)
            return fail(r,
                format("size mismatch: photo is %dx%d but %s is %dx%d", W, H, roles[i],
                    images[i]->spec().width, images[i]->spec().height));
    if (photo.spec().nchannels < 3)
        return fail(
            r, format("photo has %d channel(s); R, G, B are needed", photo.spec().nchannels));
    {
        std::string why;
        if (!find_layout_channels(proxy.spec(), k_proxy_layout, in.proxy_channel, &why))
            return fail(r, "proxy " + why);
    }
    if (!sun.automatic) {
        const V3d l = sun.direction;
        if (!std::isfinite(l.x) || !std::isfinite(l.y) || !std::isfinite(l.z) || l.length() < 1e-9)
            return fail(r, "sun direction is not a finite non-zero vector");
    }
    if (!(o.mean_albedo > 0 && o.mean_albedo <= 1))
        return fail(r, "mean_albedo must be in (0, 1]");
    if (o.gauge == GaugeMode::Region)
        for (double v : o.known_albedo)
            if (!(v > 0 && v <= 1))
                return fail(r, "known_albedo must be three values in (0, 1]");
    in.W = W, in.H = H;
    in.pc = photo.spec().nchannels, in.xc = proxy.spec().nchannels;
    in.sc = strokes.spec().nchannels;
    in.photo_px = read_all(photo), in.proxy_px = read_all(proxy), in.stroke_px = read_all(strokes);
    return true;
}

// ---------------------------------------------------------------------------
// Step 2: the stroke pixels
// ---------------------------------------------------------------------------

// The stroke pixels and everything per pixel the solve needs.
struct StrokeSet {
    int n = 0;
    int width = 0, height = 0; // of the image
    std::vector<int> x, y, label, material; // label: the user's material number
    std::vector<V3d> normal, view;
    std::vector<double> sun_visible, sky; // s_p, C_p
    std::vector<std::array<double, 3>> photo;
    std::vector<std::array<double, 3>> bounce; // R_p (0 without interreflection)
    std::vector<float> visibility; // V_p
    std::vector<double> smooth_weight; // m_p
    int nmaterials = 0;
    std::vector<int> material_label; // dense index -> label
    std::vector<int> index_of; // per image pixel: its stroke index, or -1
    std::map<int, int> dense_of_label;
};

// The stroke image must be in the README's encoding: every value v is 0 or
// label/255 for an integer label 1..255 (8- and 16-bit files give exactly that, a
// half-float EXR within 0.13 of an integer). Anything else — raw labels 1.0, 2.0 in
// a float EXR, values above 1 or below 0, values between the steps — is an error
// naming the values found and the encoding expected.
bool
check_stroke_encoding(StrokeSolveResult& r, const SolveInputs& in)
{
    std::map<float, long> off_grid; // value -> count (values off the k/255 grid)
    std::map<float, long> found; // a sample of the non-zero values
    long nonzero = 0, integral = 0, nonfinite = 0;
    for (int y = 0; y < in.H; ++y)
        for (int x = 0; x < in.W; ++x) {
            const float v = in.stroke_at(x, y);
            if (!std::isfinite(v)) {
                ++nonfinite;
                continue;
            }
            if (v == 0.0f)
                continue;
            ++nonzero;
            if (found.size() < 16 || found.count(v))
                ++found[v];
            if (v >= 1.0f && v == std::floor(v))
                ++integral;
            const double label = double(v) * 255.0;
            if (v < 0.0f || v > 1.0f + 0.5f / 255.0f || std::abs(label - std::round(label)) > 0.25)
                ++off_grid[v];
        }
    auto list = [](const std::map<float, long>& values) {
        std::string out;
        int shown = 0;
        for (const auto& [v, count] : values) {
            if (shown++ == 8) {
                out += ", ...";
                break;
            }
            out += (out.empty() ? "" : ", ") + format("%.9g (%ld px)", v, count);
        }
        return out;
    };
    const char* expected = "the encoding expected is value = label/255 with label 1..127 for "
                           "material k lit and 129..255 for material k = label - 128 in shadow "
                           "(8-bit PNG pixel value = label; float EXR 1/255 = 0.00392157 for "
                           "material 1, 129/255 = 0.505882 for material 1 in shadow)";
    if (nonfinite)
        return fail(r, format("strokes: %ld pixel(s) are NaN or Inf; %s", nonfinite, expected));
    if (!off_grid.empty())
        return fail(
            r, "strokes: values outside the stroke encoding: " + list(off_grid) + "; " + expected);
    if (nonzero > 0 && integral == nonzero)
        return fail(r,
            "strokes: every non-zero value is a whole number (" + list(found)
                + "), which looks like raw labels; " + expected);
    return true;
}

bool
collect_strokes(
    StrokeSolveResult& r, const SolveInputs& in, const StrokeSolveSettings& o, StrokeSet& set)
{
    const int W = in.W, H = in.H;
    if (!check_stroke_encoding(r, in))
        return false;
    set.index_of.assign(size_t(W) * H, -1);
    set.width = W, set.height = H;
    long n_labelled = 0, n_off_proxy = 0, n_bad_photo = 0, n_nonunit = 0, n_label128 = 0;
    long n_bad_normal = 0, n_zero_normal = 0;
    int first_bad_x = -1, first_bad_y = -1, first_zero_x = -1, first_zero_y = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const float v = in.stroke_at(x, y);
            if (std::isfinite(v) && std::lround(double(v) * 255.0) == 128)
                ++n_label128;
            int material;
            bool shadow;
            decode_stroke_label(v, material, shadow);
            if (material == 0)
                continue;
            ++n_labelled;
            const float coverage = in.proxy_at(x, y, k_proxy_coverage);
            if (!(coverage >= 0.999f)) { // silhouette or off the proxy: no usable normal
                ++n_off_proxy;
                continue;
            }
            V3d n(in.proxy_at(x, y, 0), in.proxy_at(x, y, 1), in.proxy_at(x, y, 2));
            const double len = n.length();
            if (std::isfinite(len) && len < 1e-6) {
                if (n_zero_normal++ == 0)
                    first_zero_x = x, first_zero_y = y;
                continue;
            }
            if (!std::isfinite(len)) {
                if (n_bad_normal++ == 0)
                    first_bad_x = x, first_bad_y = y;
                continue;
            }
            if (std::abs(len - 1.0) > 1e-3)
                ++n_nonunit;
            n /= len;
            std::array<double, 3> I;
            bool finite = true;
            for (int c = 0; c < 3; ++c) {
                I[c] = in.photo_at(x, y, c);
                finite = finite && std::isfinite(I[c]);
            }
            if (!finite) {
                ++n_bad_photo;
                continue;
            }
            V3d P(in.proxy_at(x, y, 3), in.proxy_at(x, y, 4), in.proxy_at(x, y, 5));
            V3d view = -P;
            view = (std::isfinite(view.length()) && view.length() > 1e-12) ? view.normalized()
                                                                           : V3d(0, 0, 1);
            auto it = set.dense_of_label.find(material);
            if (it == set.dense_of_label.end()) {
                it = set.dense_of_label.emplace(material, int(set.dense_of_label.size())).first;
                set.material_label.push_back(material);
            }
            set.index_of[size_t(y) * W + x] = set.n++;
            set.x.push_back(x);
            set.y.push_back(y);
            set.label.push_back(material);
            set.material.push_back(it->second);
            set.normal.push_back(n);
            set.view.push_back(view);
            set.sun_visible.push_back(shadow ? 0.0 : 1.0);
            set.sky.push_back(sky_factor(o.Cmodel, n));
            set.photo.push_back(I);
            set.bounce.push_back({ 0.0, 0.0, 0.0 });
            set.visibility.push_back(float(sky_factor(o.Cmodel, n) * k_inv_pi));
        }
    set.nmaterials = int(set.dense_of_label.size());
    if (n_label128)
        r.warn(format("strokes: %ld pixel(s) have label 128, which is not a material (shadow "
                      "labels are 129..255); ignored",
            n_label128));
    if (n_labelled == 0 && n_label128)
        return fail(r,
            format("strokes: no material stroke pixels: the only non-zero label is 128 (%ld "
                   "pixel(s)), which is not a material (materials are 1..127, shadows "
                   "129..255; labels are round(value*255), see the operator help)",
                n_label128));
    if (n_labelled == 0)
        return fail(r,
            "strokes: no stroke pixels (every label is 0; labels are "
            "round(value*255), see the operator help)");
    if (n_zero_normal)
        return fail(r,
            format("proxy: the normal N is zero at %ld stroke pixel(s) where the coverage A is 1 "
                   "(first at x=%d, y=%d): a proxy must have a unit normal wherever A > 0 (is its "
                   "N.X/N.Y/N.Z channel filled? see plugins/proxy/README.md, \"Your own proxy\")",
                n_zero_normal, first_zero_x, first_zero_y));
    if (n_bad_normal)
        return fail(r,
            format("proxy: the normal N is NaN or Inf at %ld stroke pixel(s) "
                   "(first at x=%d, y=%d)",
                n_bad_normal, first_bad_x, first_bad_y));
    if (n_off_proxy)
        r.warn(format("strokes: %ld of %ld stroke pixel(s) lie outside the proxy or on its "
                      "silhouette (A < 1) and were ignored",
            n_off_proxy, n_labelled));
    if (n_nonunit)
        r.warn(format("proxy: %ld stroke pixel normal(s) were not unit length (| |N| - 1 | > "
                      "1e-3) and were renormalised",
            n_nonunit));
    if (n_bad_photo)
        r.warn(format("photo: %ld stroke pixel(s) are NaN or Inf and were ignored", n_bad_photo));
    if (set.n == 0)
        return fail(r,
            format("strokes: none of the %ld stroke pixel(s) is usable (on the proxy "
                   "with A = 1 and a finite photo value)",
                n_labelled));
    if (o.gauge == GaugeMode::Region && !set.dense_of_label.count(o.gauge_label))
        return fail(
            r, format("gauge=region: no usable stroke pixel has the label %d", o.gauge_label));
    return true;
}

// ---------------------------------------------------------------------------
// Step 2b: the sky each stroke pixel sees and the light the proxy sends it
// ---------------------------------------------------------------------------

// The proxy as a ray-tracing mesh (dfx/sky_visibility.h) and the photo as the
// radiance its pixels send (a Lambertian proxy sends towards any other surface what
// it sends to the camera).
struct ProxyLight {
    ProxyPixels pixels;
    ProxyOccluder occluder;
    std::vector<float> radiance; // photo RGB per pixel, 0 where not finite
    bool traced = false; // rays are traced (visibility or interreflection)
    bool interreflection = false;
};

// V_p (C_p = π·V_p with Cmodel=visibility) and R_p (with interreflection) for every
// stroke pixel, from `visibility_rays` cosine-weighted rays against the proxy mesh.
bool
trace_stroke_light(StrokeSolveResult& r, const SolveInputs& in, const StrokeSolveSettings& o,
    StrokeSet& set, ProxyLight& pl, int nthreads)
{
    const bool visibility = o.Cmodel == SkyModel::Visibility;
    pl.traced = visibility || o.interreflection == Interreflection::On;
    if (!pl.traced)
        return true;
    const int W = in.W, H = in.H;
    const size_t n = size_t(W) * H;
    pl.pixels.width = W, pl.pixels.height = H;
    pl.pixels.normal.assign(3 * n, 0.0f);
    pl.pixels.position.assign(3 * n, 0.0f);
    pl.pixels.coverage.assign(n, 0.0f);
    pl.radiance.assign(3 * n, 0.0f);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            bool finite = true;
            for (int k = 0; k < 6; ++k)
                finite = finite && std::isfinite(in.proxy_at(x, y, k));
            const float a = in.proxy_at(x, y, k_proxy_coverage);
            if (!finite || !(a > 0.0f))
                continue;
            pl.pixels.coverage[i] = a;
            for (int c = 0; c < 3; ++c) {
                pl.pixels.normal[3 * i + c] = in.proxy_at(x, y, c);
                pl.pixels.position[3 * i + c] = in.proxy_at(x, y, 3 + c);
                const float I = in.photo_at(x, y, c);
                pl.radiance[3 * i + c] = std::isfinite(I) ? I : 0.0f;
            }
        }
    SkyVisibilityOptions options;
    options.rays = o.visibility_rays;
    std::string why;
    if (!pl.occluder.build(pl.pixels, options, why))
        return fail(r, why);
    std::vector<int> pixels(size_t(set.n));
    for (int p = 0; p < set.n; ++p)
        pixels[p] = set.y[p] * W + set.x[p];
    SkyVisibilityResult sv;
    gather_sky_visibility(pl.occluder, pixels, o.visibility_rays, pl.radiance.data(), sv, nthreads);
    r.proxy_ray_hits = sv.hits;
    pl.interreflection = o.interreflection == Interreflection::On
        || (o.interreflection == Interreflection::Auto && visibility && sv.hits > 0);
    r.interreflection_used = pl.interreflection;
    double v_sum = 0, v_min = 1;
    for (int p = 0; p < set.n; ++p) {
        if (visibility) {
            set.visibility[p] = sv.visibility[p];
            set.sky[p] = k_pi * double(sv.visibility[p]);
        }
        v_sum += set.visibility[p], v_min = std::min(v_min, double(set.visibility[p]));
        if (pl.interreflection)
            for (int c = 0; c < 3; ++c)
                set.bounce[p][c] = sv.bounce[p][c];
    }
    r.info(format("proxy mesh: %zu triangles; %d rays per stroke pixel, %ld of %ld met the proxy; "
                  "sky visibility V over the strokes: mean %.4f, min %.4f; interreflection %s",
        pl.occluder.triangles(), o.visibility_rays, sv.hits, long(set.n) * o.visibility_rays,
        v_sum / std::max(1, set.n), v_min,
        pl.interreflection
            ? "on"
            : (o.interreflection == Interreflection::Off ? "off" : "off (no ray met the proxy)")));
    return true;
}

// The smoothness terms of eq. 3: m_p = 1 − 1/(1 + e^{−s(|∇I|² − c)}) on the
// photo's gradient (central differences, summed over R, G, B; NaN neighbours
// count as no gradient), and the 4-neighbour pairs of the same material with
// their weights γ1·(m_p + m_q)/2 and γ3.
struct Smoothness {
    std::vector<std::array<int, 2>> pairs;
    std::vector<double> weight_albedo, weight_specular;
};

Smoothness
smoothness_terms(const SolveInputs& in, const StrokeSolveSettings& o, StrokeSet& set)
{
    const int W = in.W, H = in.H, N = set.n;
    set.smooth_weight.resize(N);
    for (int p = 0; p < N; ++p) {
        const int x = set.x[p], y = set.y[p];
        double g2 = 0;
        for (int c = 0; c < 3; ++c) {
            const int x0 = std::max(0, x - 1), x1 = std::min(W - 1, x + 1);
            const int y0 = std::max(0, y - 1), y1 = std::min(H - 1, y + 1);
            double gx = (in.photo_at(x1, y, c) - in.photo_at(x0, y, c)) / std::max(1, x1 - x0);
            double gy = (in.photo_at(x, y1, c) - in.photo_at(x, y0, c)) / std::max(1, y1 - y0);
            if (!std::isfinite(gx))
                gx = 0;
            if (!std::isfinite(gy))
                gy = 0;
            g2 += gx * gx + gy * gy;
        }
        set.smooth_weight[p] = 1.0 - 1.0 / (1.0 + std::exp(-o.s * (g2 - o.c)));
    }
    Smoothness sm;
    for (int p = 0; p < N; ++p) {
        const int x = set.x[p], y = set.y[p];
        const int right = x + 1 < W ? set.index_of[size_t(y) * W + x + 1] : -1;
        const int down = y + 1 < H ? set.index_of[size_t(y + 1) * W + x] : -1;
        for (int q : { right, down })
            if (q >= 0 && set.material[q] == set.material[p]) {
                sm.pairs.push_back({ p, q });
                sm.weight_albedo.push_back(
                    o.gamma1 * 0.5 * (set.smooth_weight[p] + set.smooth_weight[q]));
                sm.weight_specular.push_back(o.gamma3);
            }
    }
    return sm;
}

struct Gauge {
    V3d mean_normal { 0, 0, 1 };
    double mean_C = k_pi;
    /// sky=surroundings or colour: the sky's colour is fixed, and with it the white
    /// balance; the gauge is then one scale for all channels.
    SkyColourConstraint sky;
};

// The mean stroke normal, for the gauge and the sun-fraction prior.
Gauge
mean_stroke_normal(const StrokeSet& set, const StrokeSolveSettings& o)
{
    Gauge gauge;
    V3d sum(0, 0, 0);
    for (const V3d& n : set.normal)
        sum += n;
    gauge.mean_normal = sum.length() > 1e-12 ? sum.normalized() : V3d(0, 0, 1);
    gauge.mean_C = sky_factor(o.Cmodel, gauge.mean_normal);
    if (o.Cmodel == SkyModel::Visibility && set.n > 0) { // the mean open sky of the strokes
        double c_sum = 0;
        for (double c : set.sky)
            c_sum += c;
        gauge.mean_C = c_sum / set.n;
    }
    return gauge;
}

// Per-channel scale α_c that puts (E, L, a) in the gauge (docs/design.md §6.2): E_c ← α_c E_c, L_c
// ← α_c L_c, a_c ← a_c / α_c. `mean_albedo_c` is the mean albedo over all stroke pixels (or over
// the gauge region).
bool
gauge_scale(const StrokeSolveSettings& o, const Gauge& g, const V3d& sundir,
    const std::array<double, 3>& E, const std::array<double, 3>& L,
    const std::array<double, 3>& mean_albedo_c, std::array<double, 3>& alpha)
{
    alpha = { 1, 1, 1 };
    if (g.sky.enabled) {
        // One scale: the mean albedo's luminance becomes the target's.
        const double target
            = o.gauge == GaugeMode::Region ? luminance(o.known_albedo) : o.mean_albedo;
        const double lum = luminance(mean_albedo_c);
        if (!(lum > 0))
            return false;
        alpha.fill(lum / target);
        return true;
    }
    if (o.gauge == GaugeMode::Region) {
        // The region's mean albedo becomes known_albedo: ā_c/α_c = known_c.
        for (int c = 0; c < 3; ++c)
            if (mean_albedo_c[c] > 0)
                alpha[c] = mean_albedo_c[c] / o.known_albedo[c];
        return true;
    }
    // White balance: T_c = E_c·max(n̄·l,0) + C̄·L_c is neutral after scaling, α_c = t/T_c,
    // and the mean albedo luminance Σ w_c ā_c/α_c = mean_albedo fixes t.
    const double cos_bar = std::max(0.0, g.mean_normal.dot(sundir));
    std::array<double, 3> T;
    for (int c = 0; c < 3; ++c) {
        T[c] = E[c] * cos_bar + g.mean_C * L[c];
        if (!(T[c] > 0))
            return false;
    }
    double t = 0;
    for (int c = 0; c < 3; ++c)
        t += k_luma[c] * mean_albedo_c[c] * T[c];
    t /= o.mean_albedo;
    if (!(t > 0))
        return false;
    for (int c = 0; c < 3; ++c)
        alpha[c] = t / T[c];
    return true;
}

std::string
describe_active(const LightSolution& s, bool fixed_sky)
{
    static const char* names[6]
        = { "E_B >= 0", "E_G >= E_B", "E_R >= E_G", "L_R >= 0", "L_G >= L_R", "L_B >= L_G" };
    std::string out;
    for (int i = 0; i < 6; ++i)
        if (s.active[i])
            out += (out.empty() ? "" : ", ")
                + std::string(fixed_sky && i == 3 ? "L_env >= 0" : names[i]);
    return out;
}

// The sky's colour when it is fixed (sky=surroundings or colour), luminance 1; false
// (error on r) when the surroundings cannot be made or send no light.
// sky=surroundings: the colour of the light the photo's own surroundings send the
// strokes. PhotoEnv's panorama of the photo (the frame, push-pull filled over the
// sphere; plugins/photoenv/README.md) is projected on the nine SH functions; its
// irradiance E_env(n_p) (docs/design.md §3.2, clamped at 0) on each stroke normal,
// turned into the panorama's frame by the proxy's pose (R_y(yaw)), is weighted by the
// pixel's open sky C_p/π and summed over the strokes.
bool
fixed_sky_colour(StrokeSolveResult& r, const ImageBuf& photo, const ImageBuf& proxy,
    const StrokeSet& set, const StrokeSolveSettings& o, std::array<double, 3>& colour, int nthreads)
{
    std::array<double, 3> sum = o.sky_colour;
    if (o.sky == SkyColour::Surroundings) {
        PhotoEnvSettings pes;
        pes.width = o.sky_surroundings_width;
        PhotoEnvResult env;
        if (!photo_env(env, photo, proxy, pes, {}, nthreads))
            return fail(r, "sky=surroundings: " + env.geterror());
        Sh9 sh;
        std::string why;
        if (!sh9_project(env.panorama, sh, &why, nthreads))
            return fail(r, "sky=surroundings: " + why);
        CameraPose pose;
        bool posed = false;
        if (!get_pose_metadata(proxy.spec(), pose, posed, &why))
            return fail(r, "sky=surroundings: proxy: " + why);
        const Imath::M33d pano_from_world = pose.scene_from_dfx_rotation();
        sum = { 0, 0, 0 };
        for (int p = 0; p < set.n; ++p) {
            const V3d e = sh9_irradiance(sh, apply(pano_from_world, set.normal[p]));
            const double w = set.sky[p] * k_inv_pi;
            for (int c = 0; c < 3; ++c)
                sum[c] += w * std::max(0.0, e[c]);
        }
    }
    const double lum = luminance(sum);
    if (!(lum > 0) || !(sum[0] > 0 && sum[1] > 0 && sum[2] > 0) || !std::isfinite(lum))
        return fail(r,
            format("sky=%s: the sky's colour (%.4g, %.4g, %.4g) is not positive in every "
                   "channel",
                sky_name(o.sky), sum[0], sum[1], sum[2]));
    for (int c = 0; c < 3; ++c)
        colour[c] = sum[c] / lum;
    r.info(format("sky=%s: the sky's colour is fixed to (%.4f, %.4f, %.4f) (luminance 1); only "
                  "its brightness is solved, and the white balance with it",
        sky_name(o.sky), colour[0], colour[1], colour[2]));
    return true;
}

// ---------------------------------------------------------------------------
// Step 3: the sun direction and what it makes of each pixel
// ---------------------------------------------------------------------------

// What the sun search reads: the strokes, with `photo` as their values.
SunSearchInput
sun_search_input(const StrokeSet& set, const std::vector<std::array<double, 3>>& photo)
{
    SunSearchInput in;
    in.normal = &set.normal;
    in.sun_visible = &set.sun_visible;
    in.sky = &set.sky;
    in.photo = &photo;
    in.material = &set.material;
    in.nmaterials = set.nmaterials;
    return in;
}

// The given direction, or sun=auto's estimate (with its warnings); normalised.
bool
find_sun(StrokeSolveResult& r, const StrokeSet& set, const SunChoice& sun, int nthreads, V3d& l,
    const std::vector<std::array<double, 3>>& photo)
{
    l = sun.direction;
    if (sun.automatic) {
        const SunSearchInput in = sun_search_input(set, photo);
        SunSearchResult sr;
        std::string why;
        if (!estimate_sun_direction(in, sr, why, nthreads))
            return fail(r, "sun=auto: " + why);
        l = sr.direction;
        r.sun_estimated = true;
        r.sun_uncertainty_degrees = sr.uncertainty_degrees;
        r.sun_uncertainty_curvature = sr.uncertainty_degrees;
        r.info(format("sun=auto: direction (%.5f, %.5f, %.5f), azimuth %.2f deg, elevation %.2f "
                      "deg, 95%% uncertainty %.2f deg (%d candidates, RMS residual %.4g)",
            l.x, l.y, l.z, sr.azimuth_degrees, sr.elevation_degrees, sr.uncertainty_degrees,
            sr.evaluations, sr.rms));
        if (sr.on_horizon)
            r.warn("sun=auto: the best direction lies on the horizon (the search covers the "
                   "upper hemisphere only)");
    }
    l = l.normalized();
    r.sundir = l;
    if (l.y < 0)
        r.warn(format("sun direction (%.3f, %.3f, %.3f) is below the horizon (world +Y up); "
                      "continuing with it",
            l.x, l.y, l.z));
    return true;
}

// Per-pixel geometry for this sun: cos_p = max(n·l,0), spec_p = max(n·h,0)^α.
struct PixelGeometry {
    std::vector<double> cosine, specular_lobe;
    long lit = 0; // pixels with cos_p·s_p > 0
};

PixelGeometry
pixel_geometry(const StrokeSet& set, const V3d& l, double alpha)
{
    const int N = set.n;
    PixelGeometry g;
    g.cosine.resize(N), g.specular_lobe.resize(N);
    for (int p = 0; p < N; ++p) {
        g.cosine[p] = std::max(0.0, set.normal[p].dot(l));
        V3d h = l + set.view[p];
        h = h.length() > 1e-12 ? h.normalized() : set.normal[p];
        g.specular_lobe[p] = std::pow(std::max(0.0, set.normal[p].dot(h)), alpha);
        if (g.cosine[p] * set.sun_visible[p] > 0)
            ++g.lit;
    }
    return g;
}

// Separability of sun and sky: sin² of the angle between the columns
// x_p = cos_p·s_p and y_p = C_p of the diffuse model (0 when proportional).
// When they cannot be told apart, the sun-fraction prior (with a warning).
SunFractionPrior
separability_prior(StrokeSolveResult& r, const StrokeSet& set, const PixelGeometry& geo,
    const Gauge& gauge, const V3d& l, const StrokeSolveSettings& o)
{
    double sxx = 0, sxy = 0, syy = 0;
    for (int p = 0; p < set.n; ++p) {
        const double xv = geo.cosine[p] * set.sun_visible[p], yv = set.sky[p];
        sxx += xv * xv, sxy += xv * yv, syy += yv * yv;
    }
    r.separability = (sxx > 0 && syy > 0) ? std::max(0.0, 1.0 - sxy * sxy / (sxx * syy)) : 0.0;
    r.separable = r.separability >= o.min_separability;
    SunFractionPrior prior;
    if (r.separable)
        return prior;
    prior.enabled = true;
    prior.sun_fraction = o.sun_fraction;
    prior.mean_cos = std::max(0.0, gauge.mean_normal.dot(l));
    prior.mean_C = gauge.mean_C;
    r.warn(format("sun and sky are not separable from these strokes (%s; separability %.2e < "
                  "%.2e): the sun-fraction prior sun_fraction=%.3g was used, so E_sun/L_env come "
                  "from the prior, not the photo; add shadow-labelled strokes or strokes over "
                  "varied normals",
        geo.lit == 0 ? "no stroke pixel is lit by the sun"
                     : "the normals are too uniform and there are no shadow strokes",
        r.separability, o.min_separability, o.sun_fraction));
    if (geo.lit == 0 || prior.mean_cos <= 0)
        prior.mean_cos = std::max(prior.mean_cos, 1e-3);
    return prior;
}

// The constrained light solve with the prior's weight and the colour-order
// margin set for these equations.
struct LightSolver {
    SunFractionPrior prior;
    SkyColourConstraint sky; ///< sky=surroundings or colour

    int N = 0;
    double mean_albedo = 0.25;

    LightSolution operator()(
        const LightNormalEquations& ne, const WhiteBalanceConstraint& white_balance = {}) const
    {
        SunFractionPrior pr = prior;
        if (pr.enabled) {
            double data = 0;
            for (int c = 0; c < 3; ++c)
                data += ne.xx[c] + ne.yy[c];
            const double row
                = (1 - pr.sun_fraction) * pr.mean_cos * (1 - pr.sun_fraction) * pr.mean_cos
                + pr.sun_fraction * pr.mean_C * pr.sun_fraction * pr.mean_C;
            pr.weight2 = 1e-3 * data / 3.0 / std::max(row, 1e-300);
        }
        // Margin ε of the closed colour-order constraints: 1e-6 of the light scale.
        double photo_mean = 0;
        for (int c = 0; c < 3; ++c)
            photo_mean += std::sqrt(std::max(0.0, ne.ii[c]) / N);
        const double margin = 1e-6 * k_pi * photo_mean / 3.0 / mean_albedo;
        return solve_lights_constrained(ne, pr, margin, white_balance, sky);
    }
};

// ---------------------------------------------------------------------------
// Step 4: initialisation — diffuse model, one albedo per material (paper §4.3)
// ---------------------------------------------------------------------------

// The lights and per-material reflectances as the solve goes.
struct LightState {
    std::array<double, 3> E {}, L {}, S {};
    std::vector<std::array<double, 3>> rho; // per material albedo
    std::vector<double> k_material; // per material specular k
    LightSolution light;
};

// Alternating least squares on the per-material model (one albedo and, with
// `with_specular`, one specular k per material): lights by the constrained
// solve, then each material in closed form, then the gauge. Every step uses
// sums per material only, so an iteration costs O(materials).
class Initialisation {
public:
    Initialisation(const StrokeSet& set, const PixelGeometry& geo, const Gauge& gauge, const V3d& l,
        const StrokeSolveSettings& o, const LightSolver& solve_lights, int gauge_material,
        const std::vector<double>* weight = nullptr)
        : m_gauge(gauge)
        , m_l(l)
        , m_o(o)
        , m_solve_lights(solve_lights)
        , m_gauge_material(gauge_material)
        , m_M(set.nmaterials)
        , m_sums(size_t(set.nmaterials))
    {
        // Each pixel's products times its weight (1, or its multiplicity in a bootstrap
        // resample): x = cos·s, y = C, z = spec·s, r = R (per channel), i = I.
        m_total = 0;
        for (int p = 0; p < set.n; ++p) {
            const double w = weight ? (*weight)[p] : 1.0;
            if (w == 0)
                continue;
            MaterialSums& s = m_sums[set.material[p]];
            const double xv = geo.cosine[p] * set.sun_visible[p], yv = set.sky[p],
                         zv = o.specular ? geo.specular_lobe[p] * set.sun_visible[p] : 0.0;
            s.xx += w * xv * xv, s.xy += w * xv * yv, s.yy += w * yv * yv, s.count += w;
            s.xz += w * xv * zv, s.yz += w * yv * zv, s.zz += w * zv * zv;
            m_total += w;
            for (int c = 0; c < 3; ++c) {
                const double I = set.photo[p][c], R = set.bounce[p][c];
                s.xi[c] += w * xv * I;
                s.yi[c] += w * yv * I;
                s.zi[c] += w * zv * I;
                s.ii[c] += w * I * I;
                s.xr[c] += w * xv * R;
                s.yr[c] += w * yv * R;
                s.zr[c] += w * zv * R;
                s.rr[c] += w * R * R;
                s.ir[c] += w * I * R;
            }
        }
    }

    // Diffuse-only rounds, then rounds with one specular k per material, each
    // until the lights stop moving. False when a light solve fails.
    bool run(StrokeSolveResult& r, LightState& st) const
    {
        st.rho.assign(size_t(m_M), { m_o.mean_albedo, m_o.mean_albedo, m_o.mean_albedo });
        st.k_material.assign(size_t(m_M), 0.0);
        bool first = true;
        for (bool with_specular : { false, true }) {
            if (with_specular && !m_o.specular)
                break;
            for (int it = 0; it < 2000; ++it) {
                if (!first)
                    materials_from_lights(st, with_specular);
                first = false;
                st.light = lights_from_materials(st, with_specular);
                if (!st.light.ok)
                    return fail(r, "the initial light solve failed (degenerate strokes)");
                std::array<double, 3> E_new = st.light.E, L_new = st.light.L;
                apply_gauge(st, E_new, L_new);
                double change = 0;
                for (int c = 0; c < 3; ++c)
                    change += (E_new[c] - st.E[c]) * (E_new[c] - st.E[c])
                        + (L_new[c] - st.L[c]) * (L_new[c] - st.L[c]);
                st.E = E_new;
                st.L = L_new;
                normalise_specular(st, st.light.S, with_specular);
                if (it > 0 && change <= 1e-6 * m_o.threshold)
                    break;
            }
            if (!with_specular) {
                r.E_init = st.E;
                r.L_init = st.L;
                r.info("initialisation (paper §4.3: diffuse, one albedo per material, "
                       "colour-order constraints): E_sun "
                    + rgb(st.E) + ", L_env " + rgb(st.L));
            }
        }
        r.info("initialisation refined with one specular k per material: E_sun " + rgb(st.E)
            + ", L_env " + rgb(st.L));
        return true;
    }

private:
    struct MaterialSums {
        // Columns x = cos·s, y = C, z = spec·s (see the model), and their products with I.
        double xx = 0, xy = 0, yy = 0, xz = 0, yz = 0, zz = 0, count = 0;
        std::array<double, 3> xi {}, yi {}, zi {}, ii {};
        // With the interreflected irradiance R: Σ x R, Σ y R, Σ z R, Σ R², Σ I R.
        std::array<double, 3> xr {}, yr {}, zr {}, rr {}, ir {};
    };

    LightSolution lights_from_materials(const LightState& st, bool with_specular) const
    {
        const bool free_colour = m_o.specular_colour == SpecularColour::Free;
        LightNormalEquations ne;
        for (int m = 0; m < m_M; ++m) {
            const MaterialSums& ms = m_sums[size_t(m)];
            for (int c = 0; c < 3; ++c) {
                const double r = st.rho[m][c] * k_inv_pi,
                             kz = with_specular ? st.k_material[m] : 0.0;
                // The photo less the interreflected light, I' = I − (ρ/π)·R.
                const double xi = ms.xi[c] - r * ms.xr[c], yi = ms.yi[c] - r * ms.yr[c],
                             zi = ms.zi[c] - r * ms.zr[c];
                if (free_colour) { // X = ρx/π, Z = k z (S solved)
                    ne.xx[c] += r * r * ms.xx;
                    ne.xy[c] += r * r * ms.xy;
                    ne.xz[c] += r * kz * ms.xz;
                    ne.yz[c] += r * kz * ms.yz;
                    ne.zz[c] += kz * kz * ms.zz;
                    ne.xi[c] += r * xi;
                    ne.zi[c] += kz * zi;
                } else { // S = E: X = ρx/π + k z
                    ne.xx[c] += r * r * ms.xx + 2 * r * kz * ms.xz + kz * kz * ms.zz;
                    ne.xy[c] += r * r * ms.xy + r * kz * ms.yz;
                    ne.xi[c] += r * xi + kz * zi;
                }
                ne.yy[c] += r * r * ms.yy;
                ne.yi[c] += r * yi;
                ne.ii[c] += ms.ii[c] - 2 * r * ms.ir[c] + r * r * ms.rr[c];
            }
        }
        return m_solve_lights(ne);
    }

    void materials_from_lights(LightState& st, bool with_specular) const
    {
        for (int m = 0; m < m_M; ++m) {
            const MaterialSums& ms = m_sums[size_t(m)];
            // Normal equations of I_pc ≈ ρ_c·A_pc + k·B_pc, A = (E x + L y + R)/π, B = S z.
            Eigen::Matrix4d nm = Eigen::Matrix4d::Zero();
            Eigen::Vector4d rhs = Eigen::Vector4d::Zero();
            for (int c = 0; c < 3; ++c) {
                const double e = st.E[c], lv = st.L[c];
                nm(c, c) = (e * e * ms.xx + 2 * e * lv * ms.xy + lv * lv * ms.yy + 2 * e * ms.xr[c]
                               + 2 * lv * ms.yr[c] + ms.rr[c])
                    * k_inv_pi * k_inv_pi;
                rhs(c) = (e * ms.xi[c] + lv * ms.yi[c] + ms.ir[c]) * k_inv_pi;
                if (with_specular) {
                    nm(c, 3) = nm(3, c) = st.S[c] * (e * ms.xz + lv * ms.yz + ms.zr[c]) * k_inv_pi;
                    nm(3, 3) += st.S[c] * st.S[c] * ms.zz;
                    rhs(3) += st.S[c] * ms.zi[c];
                }
            }
            if (!with_specular || !(nm(3, 3) > 0)) {
                for (int c = 0; c < 3; ++c)
                    st.rho[m][c] = nm(c, c) > 0 ? std::clamp(rhs(c) / nm(c, c), 0.0, 1.0) : 0.0;
                continue;
            }
            Eigen::Vector4d x = nm.ldlt().solve(rhs);
            if (!x.allFinite())
                x.setZero();
            // Box [0,1]: clamp k, then the albedos given k (exact for one bound active).
            const double kk = std::clamp(x(3), 0.0, 1.0);
            st.k_material[m] = kk;
            for (int c = 0; c < 3; ++c)
                st.rho[m][c] = nm(c, c) > 0
                    ? std::clamp((rhs(c) - nm(c, 3) * kk) / nm(c, c), 0.0, 1.0)
                    : 0.0;
        }
    }

    void apply_gauge(
        LightState& st, std::array<double, 3>& E_new, std::array<double, 3>& L_new) const
    {
        std::array<double, 3> mean {};
        if (m_gauge_material >= 0)
            mean = st.rho[m_gauge_material];
        else
            for (int m = 0; m < m_M; ++m)
                for (int c = 0; c < 3; ++c)
                    mean[c] += st.rho[m][c] * m_sums[size_t(m)].count / m_total;
        std::array<double, 3> alpha;
        if (gauge_scale(m_o, m_gauge, m_l, E_new, L_new, mean, alpha))
            for (int c = 0; c < 3; ++c) {
                E_new[c] *= alpha[c];
                L_new[c] *= alpha[c];
                for (int m = 0; m < m_M; ++m)
                    st.rho[m][c] = std::clamp(st.rho[m][c] / alpha[c], 0.0, 1.0);
            }
    }

    void normalise_specular(
        LightState& st, const std::array<double, 3>& S_solved, bool with_specular) const
    {
        double lum_s = 0, lum_e = 0;
        for (int c = 0; c < 3; ++c)
            lum_s += k_luma[c] * S_solved[c], lum_e += k_luma[c] * st.E[c];
        if (m_o.specular_colour == SpecularColour::Free && with_specular && lum_s > 1e-12 * lum_e
            && lum_e > 0) {
            const double r = lum_e / lum_s;
            for (int c = 0; c < 3; ++c)
                st.S[c] = S_solved[c] * r;
            for (int m = 0; m < m_M; ++m)
                st.k_material[m] = std::clamp(st.k_material[m] / r, 0.0, 1.0);
        } else {
            st.S = st.E;
        }
    }

    const Gauge& m_gauge;
    const V3d m_l;
    const StrokeSolveSettings& m_o;
    const LightSolver& m_solve_lights;
    const int m_gauge_material, m_M;
    std::vector<MaterialSums> m_sums;
    double m_total = 0; // Σ weights
};

// ---------------------------------------------------------------------------
// Step 5: Algorithm 1 — eq. 3 then eq. 4 until |ΔE|² + |ΔL|² ≤ T
// ---------------------------------------------------------------------------

// Per-pixel albedo and specular as Algorithm 1 refines them.
struct PixelState {
    std::vector<std::array<double, 3>> albedo;
    std::vector<double> k;
};

// The model of eq. 1 at stroke pixel p, channel c.
double
model_value(const StrokeSet& set, const PixelGeometry& geo, const LightState& st,
    const PixelState& px, int p, int c)
{
    return px.albedo[p][c]
        * (st.E[c] * geo.cosine[p] * set.sun_visible[p] + set.sky[p] * st.L[c] + set.bounce[p][c])
        * k_inv_pi
        + px.k[p] * geo.specular_lobe[p] * set.sun_visible[p] * st.S[c];
}

// One row of eq. 4's linear model at stroke pixel p, channel c, for a_i, k_i:
// target ≈ E_c·x + L_c·y. With S = E (the default) I ≈ E_c·(a cos s/π + k spec s) +
// L_c·(a C/π); with specular_colour=free I − S_c·(k spec s) ≈ E_c·(a cos s/π) +
// L_c·(a C/π), S as the initialisation found it (per material, where it is best
// determined; per-pixel k with a free S over-fits noise). The target is the photo less
// the interreflected light (a/π)·R.
struct LightRow {
    double x, y, target;
};
LightRow
eq4_row(const StrokeSet& set, const PixelGeometry& geo, const PixelState& px, bool free_colour,
    const std::array<double, 3>& S, int p, int c)
{
    const double xv = px.albedo[p][c] * geo.cosine[p] * set.sun_visible[p] * k_inv_pi;
    const double yv = px.albedo[p][c] * set.sky[p] * k_inv_pi;
    const double zv = px.k[p] * geo.specular_lobe[p] * set.sun_visible[p];
    const double target = set.photo[p][c] - px.albedo[p][c] * set.bounce[p][c] * k_inv_pi;
    if (free_colour)
        return { xv, yv, target - zv * S[c] };
    return { xv + zv, yv, target };
}

// The gauge as equalities inside the blocks (docs/design.md §6.2):
// with gauge=mean_albedo, Σ_p Σ_c w_c a_pc = N·mean_albedo in eq. 3 and a
// neutral T_c = E_c·max(n̄·l,0) + C̄·L_c in eq. 4; with gauge=region, the
// region's mean albedo per channel in eq. 3 (the lights are then free). Each
// block is then an exact (eq. 4) or proximal (eq. 3, γ2) minimisation of the
// same objective over a fixed feasible set, so the objective never increases.
WhiteBalanceConstraint
gauge_constraints(const StrokeSet& set, const Gauge& gauge, const V3d& l,
    const StrokeSolveSettings& o, int gauge_material, MaterialProblem& qp)
{
    const int N = set.n;
    WhiteBalanceConstraint white_balance;
    if (gauge.sky.enabled) {
        // The sky's colour fixes the white balance: only the scale is a gauge, the
        // luminance of the mean albedo (of all strokes, or of the gauge region).
        AlbedoSumConstraint mean;
        mean.weight = { k_luma[0], k_luma[1], k_luma[2] };
        double target = o.mean_albedo;
        if (gauge_material >= 0) {
            for (int p = 0; p < N; ++p)
                if (set.material[p] == gauge_material)
                    mean.pixels.push_back(p);
            target = luminance(o.known_albedo);
        }
        mean.target = double(gauge_material >= 0 ? mean.pixels.size() : size_t(N)) * target;
        qp.albedo_constraints.push_back(mean);
        return white_balance;
    }
    if (gauge_material < 0) {
        white_balance.enabled = true;
        white_balance.mean_cos = std::max(0.0, gauge.mean_normal.dot(l));
        white_balance.mean_C = gauge.mean_C;
        AlbedoSumConstraint mean;
        mean.weight = { k_luma[0], k_luma[1], k_luma[2] };
        mean.target = double(N) * o.mean_albedo;
        qp.albedo_constraints.push_back(mean);
    } else {
        std::vector<int> region;
        for (int p = 0; p < N; ++p)
            if (set.material[p] == gauge_material)
                region.push_back(p);
        for (int c = 0; c < 3; ++c) {
            AlbedoSumConstraint known;
            known.pixels = region;
            known.weight[c] = 1.0;
            known.target = double(region.size()) * o.known_albedo[c];
            qp.albedo_constraints.push_back(known);
        }
    }
    return white_balance;
}

// The objective Algorithm 1 descends (eq. 3 without its proximal term):
// J = Σ_p Σ_c (model − I)² + Σ_(p,q) γ1·m_pq·|a_p − a_q|² + Σ_(p,q) γ3·(k_p − k_q)².
double
objective(const StrokeSet& set, const PixelGeometry& geo, const Smoothness& sm,
    const LightState& st, const PixelState& px)
{
    double f = 0;
    for (int p = 0; p < set.n; ++p)
        for (int c = 0; c < 3; ++c) {
            const double model = model_value(set, geo, st, px, p, c);
            f += (model - set.photo[p][c]) * (model - set.photo[p][c]);
        }
    for (size_t i = 0; i < sm.pairs.size(); ++i) {
        const int p = sm.pairs[i][0], q = sm.pairs[i][1];
        for (int c = 0; c < 3; ++c)
            f += sm.weight_albedo[i] * (px.albedo[p][c] - px.albedo[q][c])
                * (px.albedo[p][c] - px.albedo[q][c]);
        f += sm.weight_specular[i] * (px.k[p] - px.k[q]) * (px.k[p] - px.k[q]);
    }
    return f;
}

// Iterations of eq. 3 (per-pixel a, k by FISTA) and eq. 4 (E, L). Returns the
// FISTA sweeps in total, or −1 when a light solve fails.
long
algorithm1(StrokeSolveResult& r, const StrokeSet& set, const PixelGeometry& geo,
    const Smoothness& sm, const Gauge& gauge, const V3d& l, const StrokeSolveSettings& o,
    const LightSolver& solve_lights, int gauge_material, LightState& st, PixelState& px,
    const ProgressFn& progress, int nthreads)
{
    const int N = set.n;
    const bool free_colour = o.specular_colour == SpecularColour::Free;
    px.albedo.resize(N), px.k.assign(N, 0.0);
    for (int p = 0; p < N; ++p) {
        px.albedo[p] = st.rho[set.material[p]];
        px.k[p] = st.k_material[set.material[p]];
    }
    std::vector<std::array<double, 3>> previous(N);
    MaterialProblem qp;
    qp.n = N;
    qp.A.resize(N);
    qp.B.resize(N);
    qp.I = set.photo;
    qp.gamma2 = o.gamma2;
    qp.laplacian_albedo = build_laplacian(N, sm.pairs, sm.weight_albedo);
    qp.laplacian_specular = build_laplacian(N, sm.pairs, sm.weight_specular);
    const WhiteBalanceConstraint white_balance
        = gauge_constraints(set, gauge, l, o, gauge_material, qp);
    long fista_total = 0;
    for (int it = 1; it <= o.max_iterations; ++it) {
        // eq. 3 with E_{i−1}, L_{i−1} and a_{i−1}. (The lights are copied so the
        // stores below cannot be taken to alias them.)
        const std::array<double, 3> E = st.E, L = st.L, S = st.S;
        for (int p = 0; p < N; ++p)
            for (int c = 0; c < 3; ++c) {
                qp.A[p][c] = (E[c] * geo.cosine[p] * set.sun_visible[p] + set.sky[p] * L[c]
                                 + set.bounce[p][c])
                    * k_inv_pi;
                qp.B[p][c] = o.specular ? geo.specular_lobe[p] * set.sun_visible[p] * S[c] : 0.0;
            }
        previous = px.albedo;
        const MaterialSolveStats stats = solve_material_qp(
            qp, previous, px.albedo, px.k, o.fista_max_iterations, o.fista_tolerance, nthreads);
        fista_total += stats.iterations;
        r.objective.push_back(objective(set, geo, sm, st, px));
        // eq. 4 with a_i, k_i (eq4_row).
        LightNormalEquations ne;
        for (int p = 0; p < N; ++p)
            for (int c = 0; c < 3; ++c) {
                const LightRow row = eq4_row(set, geo, px, free_colour, S, p, c);
                ne.add(c, row.x, row.y, row.target);
            }
        // The white-balance half of the gauge is an equality of this solve and the
        // mean-albedo half one of eq. 3, so no rescaling happens between the blocks.
        st.light = solve_lights(ne, white_balance);
        if (!st.light.ok) {
            fail(r, format("the light solve of iteration %d failed", it));
            return -1;
        }
        double change = 0;
        for (int c = 0; c < 3; ++c)
            change += (st.light.E[c] - st.E[c]) * (st.light.E[c] - st.E[c])
                + (st.light.L[c] - st.L[c]) * (st.light.L[c] - st.L[c]);
        st.E = st.light.E;
        st.L = st.light.L;
        if (!free_colour)
            st.S = st.E;
        r.objective.push_back(objective(set, geo, sm, st, px));
        r.iterations = it;
        r.last_change = change;
        if (progress)
            progress(0.15 + 0.8 * double(it) / o.max_iterations);
        if (change <= o.threshold) {
            r.converged = true;
            break;
        }
    }
    if (o.max_iterations == 0)
        r.converged = false;
    return fista_total;
}

// ---------------------------------------------------------------------------
// Step 6: the report and the SOLVE image
// ---------------------------------------------------------------------------

// The bootstrap over strokes (docs/design.md §6.7): the stroke pixels fall into
// blocks of bootstrap_block² image pixels; each of `bootstrap` resamples draws as many
// blocks with replacement (counter-based, deterministic) and weights each pixel by its
// block's multiplicity. Per resample: the sun direction again (sun=auto, a local search
// from the estimate) and the initialisation's lights at that direction. The reported
// sun radius is the larger of the curvature radius and the 95th percentile of the
// resamples' angles to the estimate; E_sun and L_env get, per channel, the estimate ± the
// 95th percentile of |resample − initialisation on all strokes|. Misfit that differs
// between parts of the strokes (the model error of a real photo) moves the resamples;
// noise alone moves them as much as the curvature says.
// The bootstrap's blocks: block[p] is the block of bootstrap_block² image
// pixels stroke pixel p falls in, numbered in order of first appearance;
// returns their count.
int
stroke_blocks(const StrokeSet& set, const StrokeSolveSettings& o, std::vector<int>& block)
{
    std::map<long, int> block_of_key;
    block.assign(size_t(set.n), 0);
    const int bs = std::max(1, o.bootstrap_block);
    for (int p = 0; p < set.n; ++p) {
        const long key = long(set.y[p] / bs) * 1000003L + set.x[p] / bs;
        auto it = block_of_key.emplace(key, int(block_of_key.size())).first;
        block[p] = it->second;
    }
    return int(block_of_key.size());
}

// The weights of the B bootstrap resamples: nb blocks drawn with replacement
// (counter-based, deterministic), each pixel weighted by its block's
// multiplicity.
std::vector<std::vector<double>>
bootstrap_weights(const StrokeSet& set, const std::vector<int>& block, int nb, int B)
{
    std::vector<std::vector<double>> weights(size_t(B), std::vector<double>(size_t(set.n), 0.0));
    for (int b = 0; b < B; ++b) {
        std::vector<int> count(size_t(nb), 0);
        for (int k = 0; k < nb; ++k)
            ++count[size_t(
                std::min(nb - 1, int(random01(0xb007, uint64_t(b), uint64_t(k), 0) * nb)))];
        for (int p = 0; p < set.n; ++p)
            weights[size_t(b)][size_t(p)] = count[size_t(block[p])];
    }
    return weights;
}

// The connected strokes: pixels of one label and sun state joined through
// their 4-neighbours; component[p] numbers them, component_size counts their
// pixels.
void
stroke_components(
    const StrokeSet& set, std::vector<int>& component, std::vector<int>& component_size)
{
    component.assign(size_t(set.n), -1);
    component_size.clear();
    for (int p0 = 0; p0 < set.n; ++p0) {
        if (component[size_t(p0)] >= 0)
            continue;
        const int id = int(component_size.size());
        component_size.push_back(0);
        std::vector<int> stack { p0 };
        component[size_t(p0)] = id;
        while (!stack.empty()) {
            const int p = stack.back();
            stack.pop_back();
            ++component_size.back();
            const int x = set.x[p], y = set.y[p];
            const int W = set.width;
            for (const auto& d : { std::array<int, 2> { 1, 0 }, { -1, 0 }, { 0, 1 }, { 0, -1 } }) {
                const int xx = x + d[0], yy = y + d[1];
                if (xx < 0 || yy < 0 || xx >= W || yy >= set.height)
                    continue;
                const int q = set.index_of[size_t(yy) * W + xx];
                if (q >= 0 && component[size_t(q)] < 0 && set.material[q] == set.material[p]
                    && set.sun_visible[q] == set.sun_visible[p]) {
                    component[size_t(q)] = id;
                    stack.push_back(q);
                }
            }
        }
    }
}

// The leave-one-stroke-out weights: the largest 16 connected strokes with at
// least 2 % of the pixels, each left out (weight 0) in turn when what is left
// still separates sun and sky and still holds the gauge's label.
std::vector<std::vector<double>>
leave_one_out_weights(const StrokeSet& set, const V3d& l, const StrokeSolveSettings& o,
    int gauge_material, const std::vector<int>& component, const std::vector<int>& component_size)
{
    std::vector<int> order(component_size.size());
    for (size_t k = 0; k < order.size(); ++k)
        order[k] = int(k);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
        return component_size[size_t(a)] > component_size[size_t(b)]
            || (component_size[size_t(a)] == component_size[size_t(b)] && a < b);
    });
    std::vector<std::vector<double>> jack;
    if (order.size() >= 2)
        for (size_t k = 0; k < std::min<size_t>(16, order.size()); ++k) {
            const int g = order[k];
            if (component_size[size_t(g)] < 0.02 * set.n)
                break;
            std::vector<double> w(size_t(set.n), 1.0);
            double sxx = 0, sxy = 0, syy = 0;
            long gauge_left = 0;
            const PixelGeometry g0 = pixel_geometry(set, l, o.alpha);
            for (int p = 0; p < set.n; ++p) {
                if (component[size_t(p)] == g) {
                    w[size_t(p)] = 0;
                    continue;
                }
                const double xv = g0.cosine[p] * set.sun_visible[p], yv = set.sky[p];
                sxx += xv * xv, sxy += xv * yv, syy += yv * yv;
                gauge_left += set.material[p] == gauge_material;
            }
            const double sep = (sxx > 0 && syy > 0) ? 1.0 - sxy * sxy / (sxx * syy) : 0.0;
            if (sep >= std::max(o.min_separability, 1e-3) && (gauge_material < 0 || gauge_left > 0))
                jack.push_back(std::move(w));
        }
    return jack;
}

// sun=auto: the sun direction of each resample (the B bootstrap ones, then
// the J left out) by a local search from the estimate l, and the uncertainty
// on `r`: the larger of the curvature radius and the 95th percentile of the
// resamples' angles to l. nb: the number of blocks, for the message.
std::vector<V3d>
bootstrap_sun_uncertainty(StrokeSolveResult& r, const StrokeSet& set, const V3d& l,
    const std::vector<std::array<double, 3>>& search_photo,
    const std::vector<std::vector<double>>& weights, int B, int J, int nb, int nthreads)
{
    const SunSearchInput in = sun_search_input(set, search_photo);
    // The leave-one-out directions only where the normals left still vary (else the
    // direction is not identifiable without that stroke and says nothing).
    std::vector<V3d> dirs = bootstrap_sun_directions(in, l, weights, nthreads);
    std::vector<double> angles(static_cast<size_t>(B));
    for (int b = 0; b < B; ++b)
        angles[size_t(b)] = std::acos(std::clamp(dirs[size_t(b)].dot(l), -1.0, 1.0)) * 180.0 / k_pi;
    std::sort(angles.begin(), angles.end());
    r.sun_uncertainty_bootstrap = angles[size_t(std::min(B - 1, int(std::ceil(0.95 * B)) - 1))];
    for (int j = 0; j < J; ++j) {
        const std::vector<double>& w = weights[size_t(B + j)];
        V3d mean(0, 0, 0);
        double total = 0;
        for (int p = 0; p < set.n; ++p)
            if (w[size_t(p)] > 0 && set.sun_visible[p] > 0)
                mean += set.normal[p], total += 1;
        double spread = 0;
        if (total > 0) {
            mean /= total;
            for (int p = 0; p < set.n; ++p)
                if (w[size_t(p)] > 0 && set.sun_visible[p] > 0)
                    spread += (set.normal[p] - mean).length2() / total;
        }
        if (spread > 0.02) // normals over ≥ ~8° still
            r.sun_uncertainty_bootstrap = std::max(r.sun_uncertainty_bootstrap,
                std::acos(std::clamp(dirs[size_t(B + j)].dot(l), -1.0, 1.0)) * 180.0 / k_pi);
    }
    r.sun_uncertainty_degrees = std::max(r.sun_uncertainty_curvature, r.sun_uncertainty_bootstrap);
    r.info(format("sun=auto: 95%% uncertainty %.3f deg (residual curvature %.3f deg, "
                  "bootstrap over %d stroke blocks, %d resamples, and %d strokes left out in turn, "
                  "%.3f deg)",
        r.sun_uncertainty_degrees, r.sun_uncertainty_curvature, nb, B, J,
        r.sun_uncertainty_bootstrap));
    return dirs;
}

// The lights of each resample: the initialisation at its sun direction with
// its weights; ok[b] says whether it succeeded.
void
resample_lights(const StrokeSet& set, const Gauge& gauge, const StrokeSolveSettings& o,
    const LightSolver& solve_lights, int gauge_material, const std::vector<V3d>& dirs,
    const std::vector<std::vector<double>>& weights, std::vector<LightState>& lights,
    std::vector<char>& ok, int nthreads)
{
    const int BJ = int(dirs.size());
    lights.assign(static_cast<size_t>(BJ), LightState());
    ok.assign(static_cast<size_t>(BJ), 0);
    {
        auto body = [&] {
            tbb::parallel_for(
                tbb::blocked_range<int>(0, BJ), [&](const tbb::blocked_range<int>& rr) {
                    for (int b = rr.begin(); b < rr.end(); ++b) {
                        const PixelGeometry g
                            = pixel_geometry(set, dirs[size_t(b)].normalized(), o.alpha);
                        StrokeSolveResult quiet;
                        ok[size_t(b)] = Initialisation(set, g, gauge, dirs[size_t(b)].normalized(),
                            o, solve_lights, gauge_material, &weights[size_t(b)])
                                            .run(quiet, lights[size_t(b)]);
                    }
                });
        };
        run_with_threads(nthreads, body);
    }
}

// The 95 % intervals of E_sun and L_env on `r`: per channel the estimate ±
// the larger of the 95th percentile of |resample − initialisation on all
// strokes| over the B bootstrap resamples and the largest leave-one-out
// change.
void
light_intervals(StrokeSolveResult& r, const LightState& st, const std::vector<LightState>& lights,
    const std::vector<char>& ok, int B)
{
    const int BJ = int(lights.size());
    const std::array<double, 3> E0 = r.E_init, L0 = r.L_init;
    std::array<double, 3> rel_E {}, rel_L {};
    for (int c = 0; c < 3; ++c) {
        std::vector<double> dE, dL;
        double jE = 0, jL = 0; // the largest leave-one-out change
        for (int b = 0; b < BJ; ++b)
            if (ok[size_t(b)]) {
                const double e = std::abs(lights[size_t(b)].E[c] - E0[c]),
                             v = std::abs(lights[size_t(b)].L[c] - L0[c]);
                if (b < B)
                    dE.push_back(e), dL.push_back(v);
                else
                    jE = std::max(jE, e), jL = std::max(jL, v);
            }
        if (dE.empty())
            continue;
        std::sort(dE.begin(), dE.end());
        std::sort(dL.begin(), dL.end());
        const size_t q = size_t(std::min(int(dE.size()) - 1, int(std::ceil(0.95 * dE.size())) - 1));
        rel_E[c] = st.E[c] > 0 ? std::max(dE[q], jE) / st.E[c] : 0.0;
        rel_L[c] = st.L[c] > 0 ? std::max(dL[q], jL) / st.L[c] : 0.0;
    }
    // The geometric model errors (V, R) act on every channel alike, while a colour-order
    // constraint active in the resamples can pin one channel's spread: every channel gets
    // the largest relative half-width of the three.
    const double hE = *std::max_element(rel_E.begin(), rel_E.end()),
                 hL = *std::max_element(rel_L.begin(), rel_L.end());
    for (int c = 0; c < 3; ++c) {
        r.E_low[c] = std::max(0.0, st.E[c] * (1 - hE)), r.E_high[c] = st.E[c] * (1 + hE);
        r.L_low[c] = std::max(0.0, st.L[c] * (1 - hL)), r.L_high[c] = st.L[c] * (1 + hL);
    }
    r.info("95% intervals (bootstrap): E_sun " + rgb(r.E_low) + " .. " + rgb(r.E_high) + ", L_env "
        + rgb(r.L_low) + " .. " + rgb(r.L_high));
}

void
bootstrap_uncertainty(StrokeSolveResult& r, const StrokeSet& set, const Gauge& gauge, const V3d& l,
    const StrokeSolveSettings& o, const LightSolver& solve_lights, int gauge_material,
    bool sun_automatic, const std::vector<std::array<double, 3>>& search_photo,
    const LightState& st, int nthreads)
{
    r.E_low = r.E_high = st.E;
    r.L_low = r.L_high = st.L;
    const int B = o.bootstrap;
    if (B <= 0 || set.n == 0)
        return;
    std::vector<int> block;
    const int nb = stroke_blocks(set, o, block);
    if (nb < 2) {
        r.warn("bootstrap: the strokes fill a single block, so the intervals cover noise only "
               "(bootstrap_block is larger than the strokes)");
        return;
    }
    std::vector<std::vector<double>> weights = bootstrap_weights(set, block, nb, B);
    // Leave-one-stroke-out: the connected strokes of one label and sun state (4-neighbours),
    // the largest 16 with at least 2 % of the pixels, each left out in turn when what is
    // left still separates sun and sky (and still holds the gauge's label).
    std::vector<int> component, component_size;
    stroke_components(set, component, component_size);
    const std::vector<std::vector<double>> jack
        = leave_one_out_weights(set, l, o, gauge_material, component, component_size);
    const int J = int(jack.size());
    weights.insert(weights.end(), jack.begin(), jack.end());
    const int BJ = B + J;

    std::vector<V3d> dirs(static_cast<size_t>(BJ), l);
    if (sun_automatic)
        dirs = bootstrap_sun_uncertainty(r, set, l, search_photo, weights, B, J, nb, nthreads);
    if (r.sun_estimated && r.sun_uncertainty_degrees > 10.0)
        r.warn(format("sun=auto: the sun direction is poorly constrained by these strokes "
                      "(95%% uncertainty %.1f deg); give sundir= or strokes over more "
                      "varied normals",
            r.sun_uncertainty_degrees));
    // The lights: the initialisation on each resample at its sun direction.
    std::vector<LightState> lights;
    std::vector<char> ok;
    resample_lights(
        set, gauge, o, solve_lights, gauge_material, dirs, weights, lights, ok, nthreads);
    light_intervals(r, st, lights, ok, B);
}

// The residuals of a photo are correlated over neighbouring pixels (lens blur,
// demosaicing, JPEG's 8 × 8 blocks), and a likelihood-ratio test in units of the
// per-value variance assumes they are not: it then overstates significance by about
// the correlation area. The factor here is the cluster-robust (block) variance of
// the bounds' score against the independent one: with m_pc the change the bounds make
// to the model of eq. 4 (the last Algorithm 1 step) and r_pc the unbounded fit's
// residual, κ = G/(G−1) · Σ_blocks (Σ_(p∈block, c) m·r)² / (σ²·Σ m²), over the
// bootstrap's blocks (G of them), as the bootstrap's intervals treat the same
// correlation. Independent residuals give κ ≈ 1; noise smoothed by a w × w box has w²
// times the variance in a sum, of which κ sees the part Algorithm 1's per-pixel albedo
// leaves in the residual (≈ 2–7 for w = 4 in the tests). A smooth misfit (a photo that
// does disagree) raises κ too, so the test loses power against small disagreements;
// large ones still pass the level. Returns 1 when there are fewer than 2 blocks.
double
bound_variance_factor(const StrokeSet& set, const PixelGeometry& geo, const PixelState& px,
    const StrokeSolveSettings& o, const LightState& st, const LightSolution& fit, double variance)
{
    std::vector<int> block;
    const int nb = stroke_blocks(set, o, block);
    if (nb < 2 || !(variance > 0))
        return 1.0;
    const bool free_colour = o.specular_colour == SpecularColour::Free;
    std::vector<double> score(size_t(nb), 0.0);
    double mm = 0;
    for (int p = 0; p < set.n; ++p)
        for (int c = 0; c < 3; ++c) {
            const LightRow row = eq4_row(set, geo, px, free_colour, st.S, p, c);
            const double m = row.x * (fit.E[c] - fit.unconstrained_E[c])
                + row.y * (fit.L[c] - fit.unconstrained_L[c]);
            const double residual
                = row.target - row.x * fit.unconstrained_E[c] - row.y * fit.unconstrained_L[c];
            score[size_t(block[p])] += m * residual;
            mm += m * m;
        }
    if (!(mm > 0))
        return 1.0;
    double ss = 0;
    for (double v : score)
        ss += v * v;
    return double(nb) / double(nb - 1) * ss / (variance * mm);
}

void
report_solution(StrokeSolveResult& r, const StrokeSet& set, const PixelGeometry& geo,
    const StrokeSolveSettings& o, const LightState& st, const PixelState& px,
    const LightSolution& init_light, long fista_total, const V3d& l)
{
    const int N = set.n;
    r.E_sun = st.E;
    r.L_env = st.L;
    r.S_spec = st.S;
    // Residual of eq. 1 over the stroke pixels.
    double sse = 0;
    for (int p = 0; p < N; ++p)
        for (int c = 0; c < 3; ++c) {
            const double model = model_value(set, geo, st, px, p, c);
            sse += (model - set.photo[p][c]) * (model - set.photo[p][c]);
        }
    r.residual_rms = std::sqrt(sse / (3.0 * N));

    const LightSolution& final_light = o.max_iterations > 0 ? st.light : init_light;
    const int binding = int(std::count(final_light.active.begin(), final_light.active.end(), true));
    if (binding > 0) {
        // Does the photo disagree with the bounds, or merely sit on one? A
        // likelihood-ratio test: the residual sum of squares the bounds add, in
        // units of the residual variance of the unbounded fit times the correlation
        // factor κ ≥ 1 (bound_variance_factor; 1 for the initialisation's own fit),
        // against the 99 % point of chi-squared with one degree of freedom per binding
        // bound (above the one-sided test's chi-bar-squared point: for one bound a
        // 99.5 % test). The variance is the residual per value (3N values), which the
        // per-pixel albedo makes an underestimate, so the test leans towards warning.
        static const double chi2_99[7] = { 0, 6.635, 9.210, 11.345, 13.277, 15.086, 16.812 };
        const double sse_free = std::max(0.0, final_light.unconstrained_cost + final_light.data_ii);
        const double variance = sse_free / std::max(1.0, 3.0 * N - 6.0);
        r.order_variance_factor = o.max_iterations > 0
            ? bound_variance_factor(set, geo, px, o, st, final_light, variance)
            : 1.0;
        const double kappa = std::max(1.0, r.order_variance_factor);
        const double excess = std::max(0.0, final_light.cost - final_light.unconstrained_cost);
        r.order_excess_variances = excess / std::max(variance, 1e-300);
        const double in_variances = r.order_excess_variances / kappa;
        const double level = chi2_99[std::min(binding, 6)];
        const bool fixed_sky = o.sky != SkyColour::Order;
        const std::string which = describe_active(final_light, fixed_sky);
        const std::string cost = format("%s %.3g residual variances to the fit (%.3g with "
                                        "independent residuals; correlation factor %.3g over "
                                        "%d-pixel blocks), against %.3g at the 99 %% level",
            binding == 1 ? "the bound adds" : "the bounds add", in_variances,
            r.order_excess_variances, r.order_variance_factor, o.bootstrap_block, level);
        if (in_variances > level) {
            r.order_active = true;
            r.order_active_which = which;
            r.warn("a colour-order constraint is active at the optimum (" + which
                + (fixed_sky ? "): the photo's colours disagree with a sun ordered E_R >= E_G >= "
                               "E_B under a sky of the fixed colour, so the lights are clamped "
                               "to it ("
                             : "): the photo's colours disagree with the sun-warmer-than-sky "
                               "prior, so the light colours are clamped to it (")
                + cost + ")");
        } else
            r.info("the lights sit on a bound of the colour-order constraints (" + which
                + "), and the photo is consistent with it: " + cost);
    }
    if (!r.converged && o.max_iterations > 0)
        r.warn(format("iteration cap reached: max_iterations=%d with |dE|^2+|dL|^2 = %.3g > "
                      "threshold %.3g",
            o.max_iterations, r.last_change, o.threshold));
    r.info(format("iterations %d (%s), eq. 3 FISTA sweeps %ld, last |dE|^2+|dL|^2 %.3g, RMS "
                  "residual %.6g over %d stroke pixels, %d material(s)",
        r.iterations, r.converged ? "converged" : "cap", fista_total, r.last_change, r.residual_rms,
        N, set.nmaterials));
    r.info("E_sun " + rgb(st.E) + ", L_env " + rgb(st.L) + ", specular colour " + rgb(st.S)
        + format(", sun direction (%.5f, %.5f, %.5f)", l.x, l.y, l.z));

    r.pixel_x = set.x;
    r.pixel_y = set.y;
    r.visibility = set.visibility;
    r.bounce.resize(N);
    for (int p = 0; p < N; ++p)
        for (int c = 0; c < 3; ++c)
            r.bounce[p][c] = float(set.bounce[p][c]);
    r.material = set.label;
    r.albedo.resize(N);
    r.specular.resize(N);
    for (int p = 0; p < N; ++p) {
        for (int c = 0; c < 3; ++c)
            r.albedo[p][c] = float(px.albedo[p][c]);
        r.specular[p] = float(px.k[p]);
    }
}

// The SOLVE image: the albedo texture a = π·I / (E·max(n·l,0) + π·V·L + R) for every
// proxy pixel, clamped to [0,1] (0 off the proxy and where the photo or the
// normal is not finite), k, mask and albedo on the stroke pixels, and V and R of
// every proxy pixel (the stroke pixels' from the solve, the others' from
// texture_rays rays).
void
write_solve_image(StrokeSolveResult& r, const SolveInputs& in, const ImageBuf& photo,
    const ImageBuf& proxy, const StrokeSet& set, const ProxyLight& pl, const StrokeSolveSettings& o,
    const LightState& st, const PixelState& px, const V3d& l, int nthreads)
{
    const int W = in.W, H = in.H;
    constexpr int NC = int(k_solve_layout.size());
    // V and R of the proxy pixels that are not stroke pixels.
    std::vector<float> vis(size_t(W) * H, 1.0f);
    std::vector<std::array<float, 3>> bounce(size_t(W) * H, { 0.0f, 0.0f, 0.0f });
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const V3d n(in.proxy_at(x, y, 0), in.proxy_at(x, y, 1), in.proxy_at(x, y, 2));
            const double len = n.length();
            if (std::isfinite(len) && len > 1e-6)
                vis[size_t(y) * W + x] = float(sky_factor(o.Cmodel, n / len) * k_inv_pi);
        }
    if (pl.traced) {
        std::vector<int> others;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x)
                if (in.proxy_at(x, y, k_proxy_coverage) > 0.0f
                    && set.index_of[size_t(y) * W + x] < 0)
                    others.push_back(y * W + x);
        SkyVisibilityResult sv;
        gather_sky_visibility(pl.occluder, others, o.texture_rays,
            pl.interreflection ? pl.radiance.data() : nullptr, sv, nthreads);
        for (size_t j = 0; j < others.size(); ++j) {
            if (o.Cmodel == SkyModel::Visibility)
                vis[size_t(others[j])] = sv.visibility[j];
            if (pl.interreflection)
                bounce[size_t(others[j])] = sv.bounce[j];
        }
    }
    for (int p = 0; p < set.n; ++p) {
        const size_t i = size_t(set.y[p]) * W + set.x[p];
        vis[i] = set.visibility[p];
        for (int c = 0; c < 3; ++c)
            bounce[i][c] = float(set.bounce[p][c]);
    }
    OIIO::ImageSpec spec(W, H, NC, OIIO::TypeFloat);
    spec.x = photo.spec().x;
    spec.y = photo.spec().y;
    spec.full_x = photo.spec().full_x;
    spec.full_y = photo.spec().full_y;
    spec.full_width = photo.spec().full_width;
    spec.full_height = photo.spec().full_height;
    spec.channelnames = k_solve_layout.channel_names();
    copy_dfx_metadata(spec, proxy.spec());
    std::vector<float> out(size_t(W) * H * NC, 0.0f);
    long n_texture_bad = 0;
    auto texture_rows = [&](int y0, int y1, long& bad) {
        for (int y = y0; y < y1; ++y)
            for (int x = 0; x < W; ++x) {
                float* o8 = &out[(size_t(y) * W + x) * NC];
                const size_t i = size_t(y) * W + x;
                o8[k_solve_sky_visibility] = vis[i];
                if (!(in.proxy_at(x, y, k_proxy_coverage) > 0.0f))
                    continue;
                for (int c = 0; c < 3; ++c)
                    o8[k_solve_bounce_r + c] = bounce[i][c];
                V3d n(in.proxy_at(x, y, 0), in.proxy_at(x, y, 1), in.proxy_at(x, y, 2));
                const double len = n.length();
                const int p = set.index_of[size_t(y) * W + x];
                bool finite = std::isfinite(len) && len > 1e-6;
                for (int c = 0; c < 3; ++c)
                    finite = finite && std::isfinite(in.photo_at(x, y, c));
                if (!finite) {
                    ++bad;
                    continue;
                }
                n /= len;
                // s = 1 everywhere, shadow strokes included: the renderer shades the proxy
                // with its own (geometric) shadows, so this reproduces the photo there.
                const double s_sun = 1.0;
                const double cos_l = std::max(0.0, n.dot(l)), C = k_pi * double(vis[i]);
                for (int c = 0; c < 3; ++c) {
                    const double shading
                        = (st.E[c] * cos_l * s_sun + C * st.L[c] + double(bounce[i][c])) * k_inv_pi;
                    const double a = shading > 1e-12 ? in.photo_at(x, y, c) / shading : 0.0;
                    o8[c] = float(std::clamp(a, 0.0, 1.0));
                }
                if (p >= 0) {
                    o8[3] = float(px.k[p]);
                    o8[4] = 1.0f;
                    for (int c = 0; c < 3; ++c)
                        o8[5 + c] = float(px.albedo[p][c]);
                }
            }
    };
    {
        std::vector<long> bad_rows(H, 0);
        auto body = [&] {
            tbb::parallel_for(tbb::blocked_range<int>(0, H), [&](const tbb::blocked_range<int>& r) {
                for (int y = r.begin(); y < r.end(); ++y)
                    texture_rows(y, y + 1, bad_rows[y]);
            });
        };
        run_with_threads(nthreads, body);
        for (long b : bad_rows)
            n_texture_bad += b;
    }
    if (n_texture_bad)
        r.warn(format("albedo texture: %ld proxy pixel(s) with a NaN/Inf photo value or normal "
                      "were set to 0",
            n_texture_bad));
    ImageBuf& dst = r.solve;
    dst.reset(spec);
    dst.set_pixels(OIIO::ROI(spec.x, spec.x + W, spec.y, spec.y + H, 0, 1, 0, NC), OIIO::TypeFloat,
        out.data());
    OIIO::ImageSpec& ds = dst.specmod();
    const auto& E = st.E;
    const auto& L = st.L;
    const auto& S = st.S;
    set_float_array(ds, "dfx:Esun", { float(E[0]), float(E[1]), float(E[2]) });
    set_float_array(ds, "dfx:Lenv", { float(L[0]), float(L[1]), float(L[2]) });
    set_float_array(ds, "dfx:specular_colour", { float(S[0]), float(S[1]), float(S[2]) });
    set_float_array(ds, "dfx:sundir", { float(l.x), float(l.y), float(l.z) });
    ds.attribute("dfx:Cmodel", sky_model_name(o.Cmodel));
    ds.attribute("dfx:iterations", r.iterations);
    ds.attribute("dfx:residual", float(r.residual_rms));
    ds.attribute("dfx:sun_uncertainty", float(r.sun_uncertainty_degrees));
    set_float_array(
        ds, "dfx:Esun_low", { float(r.E_low[0]), float(r.E_low[1]), float(r.E_low[2]) });
    set_float_array(
        ds, "dfx:Esun_high", { float(r.E_high[0]), float(r.E_high[1]), float(r.E_high[2]) });
    set_float_array(
        ds, "dfx:Lenv_low", { float(r.L_low[0]), float(r.L_low[1]), float(r.L_low[2]) });
    set_float_array(
        ds, "dfx:Lenv_high", { float(r.L_high[0]), float(r.L_high[1]), float(r.L_high[2]) });
    ds.attribute("dfx:interreflection", int(pl.interreflection));
    ds.attribute("dfx:visibility_rays", o.visibility_rays);
    const bool fixed_sky = o.sky != SkyColour::Order;
    ds.attribute("dfx:gauge",
        o.gauge == GaugeMode::Region
            ? format("region label %d albedo %g,%g,%g%s", o.gauge_label, o.known_albedo[0],
                o.known_albedo[1], o.known_albedo[2], fixed_sky ? " (luminance)" : "")
            : format("mean_albedo %g, %s", o.mean_albedo,
                fixed_sky ? "sky colour fixed" : "white-balanced"));
    ds.attribute("dfx:sky", sky_name(o.sky));
    if (fixed_sky)
        set_float_array(ds, "dfx:sky_colour",
            { float(r.sky_colour[0]), float(r.sky_colour[1]), float(r.sky_colour[2]) });
}

} // namespace

// ---------------------------------------------------------------------------
// The solve
// ---------------------------------------------------------------------------

bool
stroke_solve(StrokeSolveResult& r, const ImageBuf& photo, const ImageBuf& proxy,
    const ImageBuf& strokes, const StrokeSolveSettings& o, OIIO::ROI roi, int nthreads)
{
    auto progress = [&](double f) {
        if (o.progress)
            o.progress(f);
    };
    if (!require_no_roi(
            r, roi, "a ROI is not supported (the lights are fitted to every stroke pixel)"))
        return false;

    // 1. Inputs and the sun direction asked for.
    SunChoice sun;
    SolveInputs in;
    if (!resolve_sun(r, o, proxy.spec(), sun) || !read_inputs(r, photo, proxy, strokes, o, sun, in))
        return false;

    // 2. Stroke pixels, the smoothness terms, the mean stroke normal.
    StrokeSet set;
    if (!collect_strokes(r, in, o, set))
        return false;
    ProxyLight pl;
    if (!trace_stroke_light(r, in, o, set, pl, nthreads))
        return false;
    const Smoothness sm = smoothness_terms(in, o, set);
    Gauge gauge = mean_stroke_normal(set, o);
    if (o.sky != SkyColour::Order) {
        gauge.sky.enabled = true;
        if (!fixed_sky_colour(r, photo, proxy, set, o, gauge.sky.colour, nthreads))
            return false;
        r.sky_colour = gauge.sky.colour;
    }
    progress(0.02);

    // 3. The sun, the per-pixel geometry, the prior when sun and sky cannot be told apart.
    V3d l;
    if (!find_sun(r, set, sun, nthreads, l, set.photo))
        return false;
    const int gauge_material
        = o.gauge == GaugeMode::Region ? set.dense_of_label[o.gauge_label] : -1;
    LightSolver solve_lights;
    solve_lights.sky = gauge.sky;
    solve_lights.N = set.n;
    solve_lights.mean_albedo = o.mean_albedo;
    // The photo the sun search fits (eq. 2 has no interreflection term): the photo less
    // the interreflected light (ρ/π)·R with the per-material albedo of an initialisation
    // at the first estimate; then the search again on it.
    std::vector<std::array<double, 3>> search_photo = set.photo;
    if (sun.automatic && pl.interreflection) {
        const PixelGeometry geo0 = pixel_geometry(set, l, o.alpha);
        LightSolver solver0 = solve_lights;
        StrokeSolveResult quiet;
        solver0.prior = separability_prior(quiet, set, geo0, gauge, l, o);
        LightState st0;
        if (Initialisation(set, geo0, gauge, l, o, solver0, gauge_material).run(quiet, st0)) {
            for (int p = 0; p < set.n; ++p)
                for (int c = 0; c < 3; ++c)
                    search_photo[p][c] -= st0.rho[set.material[p]][c] * set.bounce[p][c] * k_inv_pi;
            if (!find_sun(r, set, sun, nthreads, l, search_photo))
                return false;
        }
    }
    progress(0.1);
    const PixelGeometry geo = pixel_geometry(set, l, o.alpha);
    solve_lights.prior = separability_prior(r, set, geo, gauge, l, o);

    // 4. Initialisation (paper §4.3).
    LightState st;
    if (!Initialisation(set, geo, gauge, l, o, solve_lights, gauge_material).run(r, st))
        return false;
    const LightSolution init_light = st.light;
    progress(0.15);

    // 5. Algorithm 1.
    PixelState px;
    const long fista_total = algorithm1(
        r, set, geo, sm, gauge, l, o, solve_lights, gauge_material, st, px, o.progress, nthreads);
    if (fista_total < 0)
        return false;

    // 6. The uncertainties, the report and the SOLVE image.
    bootstrap_uncertainty(r, set, gauge, l, o, solve_lights, gauge_material, sun.automatic,
        search_photo, st, nthreads);
    report_solution(r, set, geo, o, st, px, init_light, fista_total, l);
    write_solve_image(r, in, photo, proxy, set, pl, o, st, px, l, nthreads);
    progress(1.0);
    return true;
}

StrokeSolveResult
stroke_solve(const ImageBuf& photo, const ImageBuf& proxy, const ImageBuf& strokes,
    const StrokeSolveSettings& settings, OIIO::ROI roi, int nthreads)
{
    StrokeSolveResult r;
    if (!stroke_solve(r, photo, proxy, strokes, settings, roi, nthreads) && !r.has_error())
        r.error("MaterialStrokeSolve: failed");
    return r;
}

} // namespace dfx
