// SPDX-License-Identifier: Apache-2.0
#include "glass_template.h"

#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/strutil.h>

#include <dfx/blur.h>
#include <dfx/camera.h>
#include <dfx/constants.h>
#include <dfx/finite.h>
#include <dfx/image_io.h>
#include <dfx/layouts.h>
#include <dfx/metadata.h>

using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::ROI;

namespace dfx {

namespace {

namespace IBA = OIIO::ImageBufAlgo;
using namespace glass;

/// Number of blurred levels between the clear background (k = 0) and the full
/// fog (k = K): the gloss map picks and blends two neighbouring levels.
constexpr int k_fog_levels = 4;

std::string
size_text(const ImageSpec& s)
{
    return std::to_string(s.width) + "x" + std::to_string(s.height);
}

/// Wall seconds since the last call; process CPU seconds (all threads) into
/// `cpu` (the report's stage timings).
class Lap {
public:
    double operator()(double* cpu = nullptr)
    {
        const auto now = std::chrono::steady_clock::now();
        const std::clock_t now_cpu = std::clock();
        const double seconds = std::chrono::duration<double>(now - m_last).count();
        if (cpu)
            *cpu = double(now_cpu - m_last_cpu) / CLOCKS_PER_SEC;
        m_last = now;
        m_last_cpu = now_cpu;
        return seconds;
    }

private:
    std::chrono::steady_clock::time_point m_last = std::chrono::steady_clock::now();
    std::clock_t m_last_cpu = std::clock();
};

/// The view through the pane before droplets: the background where the gloss
/// map G is 0 (bit for bit), else a blur whose width follows G — linear blend
/// of the two pre-blurred levels around G·K — veiled by scattered room light.
ImageBuf
fogged_base(const ImageBuf& background, const ImageBuf& gloss, const GlassTemplateSettings& s,
    bool any_fog, int nthreads)
{
    ImageBuf base;
    base.copy(background, OIIO::TypeFloat);
    if (!any_fog)
        return base;
    // Only the bounding box of G > 0 is blurred (the kernel still reads around it).
    const int w = background.spec().width, h = background.spec().height;
    const float* g = static_cast<const float*>(gloss.localpixels());
    ROI box(w, 0, h, 0, 0, 1, 0, background.nchannels());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            if (g[size_t(y) * w + x] > 0.0f) {
                box.xbegin = std::min(box.xbegin, x);
                box.xend = std::max(box.xend, x + 1);
                box.ybegin = std::min(box.ybegin, y);
                box.yend = std::max(box.yend, y + 1);
            }
    if (box.xbegin >= box.xend)
        return base;
    std::vector<ImageBuf> levels(k_fog_levels + 1);
    for (int k = 1; k <= k_fog_levels; ++k)
        gaussian_blur_image(levels[k], background, s.fog_blur * k / k_fog_levels, box, nthreads);
    const int nch = background.spec().nchannels;
    float* out = static_cast<float*>(base.localpixels());
    std::vector<const float*> level_px(k_fog_levels + 1);
    level_px[0] = static_cast<const float*>(background.localpixels()); // float, local (caller)
    for (int k = 1; k <= k_fog_levels; ++k)
        level_px[k] = static_cast<const float*>(levels[k].localpixels());
    for (size_t p = 0; p < size_t(w) * h; ++p) {
        const float G = g[p];
        if (G <= 0.0f)
            continue;
        const float x = G * k_fog_levels;
        const int k = std::min(int(x), k_fog_levels - 1);
        const float frac = x - k;
        const float veil = s.fog_veil * G;
        for (int c = 0; c < nch; ++c) {
            const float a = level_px[k][p * nch + c], b = level_px[k + 1][p * nch + c];
            const float blurred
                = frac == 0.0f ? a : (frac == 1.0f ? b : (1.0f - frac) * a + frac * b);
            const float veil_colour = c < 3 ? s.fog_color[c] : blurred;
            out[p * nch + c] = veil > 0.0f ? (1.0f - veil) * blurred + veil * veil_colour : blurred;
        }
    }
    return base;
}

} // namespace

const ParamTable<GlassTemplateSettings>&
glass_template_params()
{
    using S = GlassTemplateSettings;
    static const auto table
        = ParamTable<S>()
              .add("black_below", &S::black_below,
                  "template value below which a pixel is black (fog)", 0, 1)
              .add("white_above", &S::white_above,
                  "template value above which a pixel is white (clear glass)", 0, 1)
              .add("grey_min_width", &S::grey_min_width,
                  "grey slivers narrower than this (px, e.g. antialiased edges) become black/white",
                  0, 100)
              .add("density", &S::density,
                  "grey: fraction of the grey area covered by droplet strokes", 0, 0.9)
              .add("radius", &S::radius,
                  "grey: droplet radius range min,max in pixels (log-uniform)")
              .add("elongation", &S::elongation,
                  "grey: ellipse stretch e, semi-axes r(1+e·u), r/(1+e·u)", 0, 2)
              .add("gap", &S::gap, "grey: clear distance kept between droplet strokes, pixels", 0,
                  1000)
              .add("max_droplets", &S::max_droplets,
                  "grey: refuse densities that need more droplets", 0, 1e8)
              .add("aspect", &S::aspect, "droplet peak height / d_max (StrokeToHeightfield)", 0.01,
                  5)
              .add("exponent", &S::exponent, "n of the profile g^(1/n) (StrokeToHeightfield)", 0.1,
                  100)
              .add("smooth", &S::smooth,
                  "Gaussian σ of the height field, pixels (StrokeToHeightfield)", 0, 100)
              .add("fog_density", &S::fog_density,
                  "black: fraction of the black area covered by tiny dots", 0, 0.99)
              .add("dot_size", &S::dot_size, "black: dot radius in pixels", 0.3, 8)
              .add("gloss_window", &S::gloss_window,
                  "black: Gaussian width measuring the local dot density, pixels", 0, 1000)
              .add("fog_blur", &S::fog_blur,
                  "black: blur width (oiiotool --blur W) where the gloss map is 1", 0, 2000)
              .add("fog_veil", &S::fog_veil,
                  "black: fraction of scattered fog_color light where the gloss is 1", 0, 1)
              .add("fog_color", &S::fog_color, "black: scene-linear colour of the fog veil")
              .add("hfov", &S::hfov,
                  "horizontal field of view, degrees (0: dfx:hfov, EXIF, else 50 mm)", 0, 179)
              .add("glass_distance", &S::glass_distance, "camera to glass, metres", 1e-4, 1e6)
              .add("background_distance", &S::background_distance,
                  "glass to background plane, metres", 0, 1e9)
              .add("ior", &S::ior, "index of refraction of the droplets", 1, 3)
              .add("key_dir", &S::key_dir,
                  "direction towards the key light, camera space (+Z = behind camera)")
              .add("key_color", &S::key_color, "key light radiance (scene-linear)")
              .add("key_size", &S::key_size, "key light angular radius, degrees", 0.1, 90)
              .add("fill_dir", &S::fill_dir, "direction towards the fill light, camera space")
              .add("fill_color", &S::fill_color, "fill light radiance (scene-linear; 0 = off)")
              .add("fill_size", &S::fill_size, "fill light angular radius, degrees", 0.1, 90)
              .add("room", &S::room, "uniform radiance of the room seen in reflections / past TIR")
              .add("env", &S::env,
                  "lat-long panorama file for the room instead of `room` (camera looks at its "
                  "seam, -Z)")
              .add("env_scale", &S::env_scale, "multiplier of the env panorama", 0, 1e6)
              .add("env_yaw", &S::env_yaw, "rotation of the env panorama about +Y, degrees", -360,
                  360)
              .add("samples", &S::samples, "sub-pixel samples per axis on droplet pixels", 1, 16)
              .add("seed", &S::seed, "random seed (droplets, dots, sub-pixel jitter)", 0,
                  2147483647);
    return table;
}

namespace {

// Step 0: settings the building blocks cannot check themselves.
bool
check_settings(GlassTemplateResult& out, const ImageBuf& templ_in, const ImageBuf& background_in,
    const GlassTemplateSettings& s)
{
    auto fail = [&](std::string why) {
        out.error(std::move(why));
        return false;
    };
    if (!templ_in.initialized() || templ_in.spec().width <= 0 || templ_in.spec().height <= 0
        || templ_in.spec().nchannels <= 0)
        return fail("the template is empty (no pixels)");
    if (!background_in.initialized() || background_in.spec().width <= 0
        || background_in.spec().height <= 0 || background_in.spec().nchannels <= 0)
        return fail("the background is empty (no pixels)");
    if (!(s.black_below <= s.white_above))
        return fail(OIIO::Strutil::fmt::format("black_below={} is above white_above={}: the grey "
                                               "band [black_below, white_above] would be empty",
            s.black_below, s.white_above));
    if (!(s.radius.x > 0 && s.radius.x <= s.radius.y))
        return fail(OIIO::Strutil::fmt::format(
            "radius={},{}: need 0 < min <= max (pixels)", s.radius.x, s.radius.y));
    if (!(s.key_dir.length() > 0))
        return fail("key_dir must not be the zero vector");
    if (!(s.fill_dir.length() > 0))
        return fail("fill_dir and fill_color need three values each, fill_dir not zero");
    return true;
}

// Step 1: the template at the background's size (nearest neighbour: a filtered
// resize would invent grey fringes between black and white regions), split
// into the sub-templates T_b, T_g, T_w.
bool
template_regions(GlassTemplateResult& out, const ImageBuf& templ_in, const ImageSpec& bspec,
    const GlassTemplateSettings& s, int nthreads, RegionMap& regions)
{
    GlassTemplateReport& report = out.report;
    const int w = bspec.width, h = bspec.height;
    ImageBuf templ;
    if (templ_in.spec().width != w || templ_in.spec().height != h) {
        templ = IBA::resample(templ_in, /*interpolate=*/false,
            ROI(0, w, 0, h, 0, 1, 0, templ_in.nchannels()), nthreads);
        if (templ.has_error()) {
            out.error("could not resample the template: " + templ.geterror());
            return false;
        }
        report.template_resampled = true;
        out.warn("template is " + size_text(templ_in.spec()) + " but the background is "
            + size_text(bspec) + ": template resampled (nearest neighbour) to " + size_text(bspec));
    } else {
        templ.copy(templ_in, OIIO::TypeFloat);
        templ.set_origin(0, 0);
    }
    regions = classify_template(templ, s.black_below, s.white_above);
    report.thin_grey_removed = remove_thin_grey(
        regions, s.grey_min_width, 0.5f * (s.black_below + s.white_above), nthreads);
    if (report.thin_grey_removed > 0)
        out.warnfmt("{} grey template pixels in slivers narrower than grey_min_width={} px (e.g. "
                    "antialiased black/white edges) were made black or white",
            report.thin_grey_removed, s.grey_min_width);
    report.white_pixels = regions.count[k_white];
    report.grey_pixels = regions.count[k_grey];
    report.black_pixels = regions.count[k_black];
    return true;
}

// Step 2: grey — droplet strokes (Poisson-disc) ⊙ T_g, then their height
// field by StrokeToHeightfield (one channel, pixels).
bool
grey_height_field(GlassTemplateResult& out, const RegionMap& regions,
    const GlassTemplateSettings& s, int nthreads, ImageBuf& height_field, Lap& lap)
{
    GlassTemplateReport& report = out.report;
    DropletPatternSettings pattern;
    pattern.coverage = s.density;
    pattern.radius_min = s.radius.x;
    pattern.radius_max = s.radius.y;
    pattern.elongation = s.elongation;
    pattern.gap = s.gap;
    pattern.seed = s.seed;
    report.droplets_wanted = expected_droplet_count(pattern, regions.count[k_grey]);
    if (report.droplets_wanted > double(s.max_droplets)) {
        out.errorfmt("density={} over {} grey pixels with radius={},{} needs about {:.0f} "
                     "droplets, more than max_droplets={}; lower density, raise the radius "
                     "range, or raise max_droplets",
            s.density, regions.count[k_grey], s.radius.x, s.radius.y, report.droplets_wanted,
            s.max_droplets);
        return false;
    }
    const size_t target = size_t(std::llround(report.droplets_wanted));
    const std::vector<DropletStroke> strokes
        = place_droplet_strokes(regions, pattern, target, 40 * target + 1000);
    report.droplets_placed = strokes.size();
    if (target > 0 && strokes.size() < size_t(0.9 * target))
        out.warnfmt("only {} of the {} droplets asked for fit without overlapping (density={} is "
                    "near the Poisson-disc limit for gap={}); the grey regions are less covered "
                    "than asked",
            strokes.size(), target, s.density, s.gap);
    if (s.progress)
        s.progress(0.05);
    report.seconds_pattern = lap(&report.cpu_seconds_pattern);

    HeightfieldSettings heightfield;
    heightfield.aspect = s.aspect;
    heightfield.n = s.exponent;
    heightfield.sigma = s.smooth;
    const ImageBuf stroke_image = rasterize_strokes(regions, strokes);
    HeightfieldResult hf;
    if (!stroke_to_heightfield(hf, stroke_image, heightfield, {}, nthreads)) {
        out.error("StrokeToHeightfield: " + hf.geterror());
        return false;
    }
    if (hf.report.removed_small > 0)
        out.warnfmt("{} droplet strokes under StrokeToHeightfield's min_area={} pixels (tiny, or "
                    "cut by the grey region's edge) were dropped",
            hf.report.removed_small, heightfield.min_area);
    report.droplets_rendered = size_t(hf.report.droplets);
    height_field = IBA::channels(hf.heightfield, 1, { 0 });
    if (s.progress)
        s.progress(0.15);
    report.seconds_heightfield = lap(&report.cpu_seconds_heightfield);
    return true;
}

// Step 4's scene: the pane and its lights from the settings, the focal length
// from hfov (else the background's dfx:hfov, EXIF, a 50 mm lens).
PaneScene
pane_scene(const GlassTemplateSettings& s, const ImageSpec& bspec)
{
    PaneScene scene;
    scene.glass_distance = s.glass_distance;
    scene.background_distance = s.background_distance;
    scene.ior = s.ior;
    scene.key_direction = s.key_dir.normalized();
    scene.key_radiance = s.key_color;
    scene.key_radius_degrees = s.key_size;
    scene.fill_direction = s.fill_dir.normalized();
    scene.fill_radiance = s.fill_color;
    scene.fill_radius_degrees = s.fill_size;
    scene.room_radiance = s.room;
    scene.environment = s.environment;
    scene.environment_scale = s.env_scale;
    scene.environment_yaw_degrees = s.env_yaw;
    scene.samples_per_axis = s.samples;
    scene.seed = s.seed;
    double hfov = s.hfov, pitch = 0, roll = 0;
    if (hfov <= 0)
        get_camera_metadata(bspec, hfov, pitch, roll);
    // On the display window: an overscan or a crop keeps the full frame's lens.
    const Camera camera = make_camera(bspec, hfov > 0 ? hfov : 0.0, 0, 0);
    scene.focal_pixels = camera.focal_pixels;
    scene.has_centre = true;
    scene.centre_x = camera.buffer_x(0.5 * camera.full_width);
    scene.centre_y = camera.buffer_y(0.5 * camera.full_height);
    return scene;
}

// Step 5: the passes, one channel each (GLASS PASSES layout).
void
write_passes(ImageBuf& passes, const ImageSpec& pspec, const ImageBuf& coverage,
    const ImageBuf& gloss, const ImageBuf& dots, const ImageBuf& height_field,
    const RegionMap& regions)
{
    passes.reset(pspec);
    float* out = static_cast<float*>(passes.localpixels());
    const float* a = static_cast<const float*>(coverage.localpixels());
    const float* g = static_cast<const float*>(gloss.localpixels());
    const float* d = static_cast<const float*>(dots.localpixels());
    const float* hp = static_cast<const float*>(height_field.localpixels());
    for (size_t p = 0; p < size_t(pspec.width) * pspec.height; ++p) {
        out[5 * p + 0] = a[p];
        out[5 * p + 1] = g[p];
        out[5 * p + 2] = d[p];
        out[5 * p + 3] = hp[p];
        out[5 * p + 4] = float(regions.region[p]);
    }
}

} // namespace

bool
glass_template(GlassTemplateResult& out, const ImageBuf& templ_in, const ImageBuf& background_in,
    const GlassTemplateSettings& s, ROI roi, int nthreads)
{
    GlassTemplateReport& report = out.report;
    report = GlassTemplateReport();
    ImageBuf& final_image = out.final_image;
    ImageBuf& passes = out.passes;
    auto stage = [&](double fraction) {
        if (s.progress)
            s.progress(fraction);
    };
    if (!require_no_roi(
            out, roi, "a ROI is not supported (the droplet pattern covers the whole pane)"))
        return false;
    Lap lap;
    // 0.–1. Inputs, and the sub-templates.
    if (!check_settings(out, templ_in, background_in, s))
        return false;
    ImageBuf background;
    background.copy(background_in, OIIO::TypeFloat);
    background.set_origin(0, 0);
    const ImageSpec& bspec = background.spec();
    const int w = bspec.width, h = bspec.height;
    RegionMap regions;
    if (!template_regions(out, templ_in, bspec, s, nthreads, regions))
        return false;
    ImageSpec pspec(w, h, 5, OIIO::TypeFloat);
    pspec.channelnames = k_glass_passes_layout.channel_names();
    pspec.attribute("dfx:height_units", "pixels");
    pspec.attribute("dfx:region_codes", "0 = white (clear), 1 = grey (droplets), 2 = black (fog)");
    pspec.attribute("dfx:seed", int(s.seed));
    if (regions.count[k_grey] == 0 && regions.count[k_black] == 0) {
        // Identity: all clear glass.
        report.identity = true;
        out.warn("template has no black or grey pixels (all white, clear glass): the background "
                 "is returned unchanged");
        final_image.copy(background);
        passes.reset(pspec);
        IBA::zero(passes);
        stage(1.0);
        return true;
    }
    if (regions.count[k_black] == size_t(w) * h)
        out.warn("template is entirely black: the whole pane is fogged and there are no droplets "
                 "(raise black_below if that is not meant)");

    // 2. Grey: droplet strokes → height field.
    lap();
    ImageBuf height_field;
    if (!grey_height_field(out, regions, s, nthreads, height_field, lap))
        return false;

    // 3. Black: tiny dots → gloss map → fogged blur.
    FogSettings fog;
    fog.density = s.fog_density;
    fog.dot_radius = s.dot_size;
    fog.window = s.gloss_window;
    fog.seed = s.seed;
    ImageBuf dots = fog_dots(regions, fog, nthreads);
    ImageBuf gloss = gloss_map(dots, regions, fog, nthreads);
    const bool any_fog = regions.count[k_black] > 0 && s.fog_density > 0 && s.fog_blur >= 1.0f;
    const ImageBuf base = fogged_base(background, gloss, s, any_fog, nthreads);
    stage(0.3);
    report.seconds_fog = lap(&report.cpu_seconds_fog);

    // 4. Droplets on the pane, refracting the clear background.
    const PaneScene scene = pane_scene(s, bspec);
    ImageBuf coverage;
    if (!render_pane(
            final_image, coverage, height_field, background, base, scene,
            [&](double f) { stage(0.3 + 0.7 * f); }, nthreads)) {
        out.error("rendering the droplets failed");
        return false;
    }
    report.seconds_render = lap(&report.cpu_seconds_render);
    copy_dfx_metadata(final_image.specmod(), background_in.spec());

    // 5. Passes and metadata.
    write_passes(passes, pspec, coverage, gloss, dots, height_field, regions);
    ImageSpec& ps = passes.specmod();
    ps.attribute("dfx:droplet_count", int(report.droplets_rendered));
    ps.attribute("dfx:glass_distance", float(scene.glass_distance));
    ps.attribute("dfx:background_distance", float(scene.background_distance));
    const double display_width = bspec.full_width > 0 ? bspec.full_width : w;
    const double hfov_degrees
        = 2.0 * std::atan(0.5 * display_width / scene.focal_pixels) * 180.0 / k_pi;
    set_camera_metadata(ps, hfov_degrees, 0, 0);
    set_camera_metadata(final_image.specmod(), hfov_degrees, 0, 0);
    stage(1.0);
    return true;
}

GlassTemplateResult
glass_template(const ImageBuf& templ, const ImageBuf& background,
    const GlassTemplateSettings& settings, ROI roi, int nthreads)
{
    GlassTemplateResult out;
    if (!glass_template(out, templ, background, settings, roi, nthreads) && !out.has_error())
        out.error("GlassTemplate: failed");
    return out;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
GlassTemplateOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "GlassTemplate";
        d.verb = "glasstemplate";
        d.help = "Droplets on a window pane from a black/grey/white template, over a background "
                 "(paper §7)";
        d.description
            = "Paper §7, Fig. 14. The template splits into sub-templates by its value v (luminance "
              "of\n"
              "the stored code values): black v < black_below, white v > white_above, grey "
              "between.\n"
              "  grey : Poisson-disc droplet strokes P_g (radius range, density = covered "
              "fraction),\n"
              "         T_g ⊙ P_g → StrokeToHeightfield (h = aspect·d_max·g^(1/n), Gaussian σ, ⊙ "
              "mask)\n"
              "         → water (IOR, exact Fresnel) on the pane at glass_distance, refracting "
              "the\n"
              "         background plane background_distance behind it (bilinear lookup); "
              "highlights of\n"
              "         a key and a fill light (discs), a uniform room (or env= panorama) seen\n"
              "         in reflections and by internally reflected light.\n"
              "  black: tiny dots (Boolean model, fog_density covered) → gloss map G = local "
              "density /\n"
              "         (0.5·fog_density), clamped, ⊙ T_b → blur of the background of width "
              "G·fog_blur\n"
              "         (OIIO gaussian, as oiiotool --blur), veiled by fog_veil·G of fog_color.\n"
              "  white: clear glass: the background bit for bit where no droplet reaches.\n"
              "Stack order: dfxtool template.png background.jpg --glasstemplate -o final.exr\n"
              "pushes the final image (colour), then the passes (data): droplet.A (coverage),\n"
              "gloss.Y, fog.dots, height (pixels), region (0 white, 1 grey, 2 black); use --swap "
              "or\n"
              "--pop to reach the final image. Deterministic for a seed, any thread count.";
        d.inputs = { { "template", PortKind::Data,
                         "black / grey / white template (resampled to the background)" },
            { "background", PortKind::Colour, "the scene seen through the glass" } };
        d.outputs
            = { { "final", PortKind::Colour, "the pane with droplets and fog over the background" },
                  { "passes", PortKind::Data, "droplet.A, gloss.Y, fog.dots, height, region" } };
        d.params = glass_template_params().declarations();
        return d;
    }();
    return d;
}

bool
GlassTemplateOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    GlassTemplateSettings settings;
    if (!glass_template_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    // env= names a file: read it as a colour input (scene-linear), like the host would.
    Item environment;
    std::string error;
    if (!settings.env.empty()) {
        if (!ctx.color)
            return ctx.fail("env=" + settings.env + ": no colour configuration to read it with");
        if (!read_item(settings.env, *ctx.color, "", environment, &error)
            || !ensure_scene_linear(environment, *ctx.color, &error, ctx.nthreads))
            return ctx.fail("env=" + settings.env + ": " + error);
        if (!check_latlong_panorama(*environment.image, "env=" + settings.env, &error))
            return ctx.fail(error);
        const NonFiniteCount bad = find_non_finite(*environment.image, {}, ctx.nthreads);
        if (bad)
            return ctx.fail("env=" + settings.env + " has "
                + describe_non_finite(bad, *environment.image)
                + "; NaN and infinite pixels are refused");
        settings.environment = environment.image.get();
    }
    GlassTemplateResult result
        = glass_template(*inputs[0].image, *inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx,
            "template '" + inputs[0].source + "', background '" + inputs[1].source + "': "))
        return false;
    const GlassTemplateReport& report = result.report;
    ctx.info(OIIO::Strutil::fmt::format(
        "regions: {} white, {} grey, {} black pixels; {} droplets placed ({:.0f} asked for)",
        report.white_pixels, report.grey_pixels, report.black_pixels, report.droplets_placed,
        report.droplets_wanted));
    ctx.info(OIIO::Strutil::fmt::format("wall (CPU) seconds: pattern {:.2f} ({:.2f}), height field "
                                        "{:.2f} ({:.2f}), fog {:.2f} ({:.2f}), "
                                        "render {:.2f} ({:.2f})",
        report.seconds_pattern, report.cpu_seconds_pattern, report.seconds_heightfield,
        report.cpu_seconds_heightfield, report.seconds_fog, report.cpu_seconds_fog,
        report.seconds_render, report.cpu_seconds_render));
    Item passes_item = Item::data(std::move(result.passes), "glasstemplate passes");
    if (report.identity) {
        // Identity is free: the background item itself.
        outputs = { inputs[1], std::move(passes_item) };
        return true;
    }
    outputs = { Item::colour(std::move(result.final_image), inputs[1].colorspace),
        std::move(passes_item) };
    return true;
}

} // namespace dfx
