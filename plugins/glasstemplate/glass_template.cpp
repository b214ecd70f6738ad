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

bool
glass_template(ImageBuf& final_image, ImageBuf& passes, const ImageBuf& templ_in,
    const ImageBuf& background_in, const GlassTemplateSettings& s, GlassTemplateReport& report,
    std::string& error, const std::function<void(double)>& progress, int nthreads)
{
    auto stage = [&](double fraction) {
        if (progress)
            progress(fraction);
    };
    using clock = std::chrono::steady_clock;
    // Wall seconds since the last call; process CPU seconds (all threads) into `cpu`.
    auto lap = [last = clock::now(), last_cpu = std::clock()](double* cpu = nullptr) mutable {
        const auto now = clock::now();
        const std::clock_t now_cpu = std::clock();
        const double seconds = std::chrono::duration<double>(now - last).count();
        if (cpu)
            *cpu = double(now_cpu - last_cpu) / CLOCKS_PER_SEC;
        last = now;
        last_cpu = now_cpu;
        return seconds;
    };
    // 0. Inputs.
    if (!templ_in.initialized() || templ_in.spec().width <= 0 || templ_in.spec().height <= 0
        || templ_in.spec().nchannels <= 0) {
        error = "the template is empty (no pixels)";
        return false;
    }
    if (!background_in.initialized() || background_in.spec().width <= 0
        || background_in.spec().height <= 0 || background_in.spec().nchannels <= 0) {
        error = "the background is empty (no pixels)";
        return false;
    }
    if (!(s.black_below <= s.white_above)) {
        error = OIIO::Strutil::fmt::format("black_below={} is above white_above={}: the grey band "
                                           "[black_below, white_above] would be empty",
            s.black_below, s.white_above);
        return false;
    }
    if (!(s.droplets.radius_min > 0 && s.droplets.radius_min <= s.droplets.radius_max)) {
        error = OIIO::Strutil::fmt::format("radius={},{}: need 0 < min <= max (pixels)",
            s.droplets.radius_min, s.droplets.radius_max);
        return false;
    }
    ImageBuf background;
    background.copy(background_in, OIIO::TypeFloat);
    background.set_origin(0, 0);
    const ImageSpec& bspec = background.spec();
    const int w = bspec.width, h = bspec.height;

    ImageBuf templ;
    if (templ_in.spec().width != w || templ_in.spec().height != h) {
        // Nearest neighbour: a filtered resize would invent grey fringes between
        // black and white regions.
        templ = IBA::resample(templ_in, /*interpolate=*/false,
            ROI(0, w, 0, h, 0, 1, 0, templ_in.nchannels()), nthreads);
        if (templ.has_error()) {
            error = "could not resample the template: " + templ.geterror();
            return false;
        }
        report.template_resampled = true;
        report.warnings.push_back("template is " + size_text(templ_in.spec())
            + " but the background is " + size_text(bspec)
            + ": template resampled (nearest neighbour) to " + size_text(bspec));
    } else {
        templ.copy(templ_in, OIIO::TypeFloat);
        templ.set_origin(0, 0);
    }

    // 1. Sub-templates T_b, T_g, T_w.
    RegionMap regions = classify_template(templ, s.black_below, s.white_above);
    report.thin_grey_removed = remove_thin_grey(
        regions, s.grey_min_width, 0.5f * (s.black_below + s.white_above), nthreads);
    if (report.thin_grey_removed > 0)
        report.warnings.push_back(
            OIIO::Strutil::fmt::format("{} grey template pixels in slivers narrower than "
                                       "grey_min_width={} px (e.g. antialiased "
                                       "black/white edges) were made black or white",
                report.thin_grey_removed, s.grey_min_width));
    report.white_pixels = regions.count[k_white];
    report.grey_pixels = regions.count[k_grey];
    report.black_pixels = regions.count[k_black];

    ImageSpec pspec(w, h, 5, OIIO::TypeFloat);
    pspec.channelnames = k_glass_passes_layout.channel_names();
    pspec.attribute("dfx:height_units", "pixels");
    pspec.attribute("dfx:region_codes", "0 = white (clear), 1 = grey (droplets), 2 = black (fog)");
    pspec.attribute("dfx:seed", int(s.seed));

    if (regions.count[k_grey] == 0 && regions.count[k_black] == 0) {
        // Identity: all clear glass.
        report.identity = true;
        report.warnings.push_back("template has no black or grey pixels (all white, clear glass): "
                                  "the background is returned unchanged");
        final_image.copy(background);
        passes.reset(pspec);
        IBA::zero(passes);
        stage(1.0);
        return true;
    }
    if (regions.count[k_black] == size_t(w) * h)
        report.warnings.push_back(
            "template is entirely black: the whole pane is fogged and there are no "
            "droplets (raise black_below if that is not meant)");

    // 2. Grey: droplet strokes, Poisson-disc, ⊙ T_g.
    lap();
    report.droplets_wanted = expected_droplet_count(s.droplets, regions.count[k_grey]);
    if (report.droplets_wanted > double(s.max_droplets)) {
        error = OIIO::Strutil::fmt::format(
            "density={} over {} grey pixels with radius={},{} needs about {:.0f} droplets, more "
            "than "
            "max_droplets={}; lower density, raise the radius range, or raise max_droplets",
            s.droplets.coverage, regions.count[k_grey], s.droplets.radius_min,
            s.droplets.radius_max, report.droplets_wanted, s.max_droplets);
        return false;
    }
    const size_t target = size_t(std::llround(report.droplets_wanted));
    DropletPatternSettings pattern = s.droplets;
    pattern.seed = s.seed;
    const std::vector<DropletStroke> strokes
        = place_droplet_strokes(regions, pattern, target, 40 * target + 1000);
    report.droplets_placed = strokes.size();
    if (target > 0 && strokes.size() < size_t(0.9 * target))
        report.warnings.push_back(OIIO::Strutil::fmt::format(
            "only {} of the {} droplets asked for fit without overlapping (density={} is near the "
            "Poisson-disc limit for gap={}); the grey regions are less covered than asked",
            strokes.size(), target, s.droplets.coverage, s.droplets.gap));
    stage(0.05);
    report.seconds_pattern = lap(&report.cpu_seconds_pattern);

    ImageBuf height_field;
    {
        const ImageBuf stroke_image = rasterize_strokes(regions, strokes);
        ImageBuf hf;
        HeightfieldReport hf_report;
        if (!stroke_to_heightfield(hf, stroke_image, s.heightfield, &hf_report, nthreads)) {
            error = "StrokeToHeightfield: " + hf.geterror();
            return false;
        }
        if (hf_report.removed_small > 0)
            report.warnings.push_back(
                OIIO::Strutil::fmt::format("{} droplet strokes under StrokeToHeightfield's "
                                           "min_area={} pixels (tiny, or cut by the "
                                           "grey region's edge) were dropped",
                    hf_report.removed_small, s.heightfield.min_area));
        report.droplets_rendered = size_t(hf_report.droplets);
        height_field = IBA::channels(hf, 1, { 0 });
    }
    stage(0.15);
    report.seconds_heightfield = lap(&report.cpu_seconds_heightfield);

    // 3. Black: tiny dots → gloss map → fogged blur.
    FogSettings fog = s.fog;
    fog.seed = s.seed;
    ImageBuf dots = fog_dots(regions, fog, nthreads);
    ImageBuf gloss = gloss_map(dots, regions, fog, nthreads);
    const bool any_fog = regions.count[k_black] > 0 && s.fog.density > 0 && s.fog_blur >= 1.0f;
    const ImageBuf base = fogged_base(background, gloss, s, any_fog, nthreads);
    stage(0.3);
    report.seconds_fog = lap(&report.cpu_seconds_fog);

    // 4. Droplets on the pane, refracting the clear background.
    PaneScene scene = s.scene;
    scene.seed = s.seed;
    {
        double hfov = s.hfov_degrees, pitch = 0, roll = 0;
        if (hfov <= 0)
            get_camera_metadata(bspec, hfov, pitch, roll);
        const Camera camera = make_camera(w, h, hfov > 0 ? hfov : 0.0, &bspec, 0, 0);
        scene.focal_pixels = camera.focal_pixels;
    }
    ImageBuf coverage;
    if (!render_pane(
            final_image, coverage, height_field, background, base, scene,
            [&](double f) { stage(0.3 + 0.7 * f); }, nthreads)) {
        error = "rendering the droplets failed";
        return false;
    }
    report.seconds_render = lap(&report.cpu_seconds_render);
    copy_dfx_metadata(final_image.specmod(), background_in.spec());

    // 5. Passes.
    passes.reset(pspec);
    {
        float* out = static_cast<float*>(passes.localpixels());
        const float* a = static_cast<const float*>(coverage.localpixels());
        const float* g = static_cast<const float*>(gloss.localpixels());
        const float* d = static_cast<const float*>(dots.localpixels());
        const float* hp = static_cast<const float*>(height_field.localpixels());
        for (size_t p = 0; p < size_t(w) * h; ++p) {
            out[5 * p + 0] = a[p];
            out[5 * p + 1] = g[p];
            out[5 * p + 2] = d[p];
            out[5 * p + 3] = hp[p];
            out[5 * p + 4] = float(regions.region[p]);
        }
    }
    ImageSpec& ps = passes.specmod();
    ps.attribute("dfx:droplet_count", int(report.droplets_rendered));
    ps.attribute("dfx:glass_distance", float(scene.glass_distance));
    ps.attribute("dfx:background_distance", float(scene.background_distance));
    set_camera_metadata(
        ps, 2.0 * std::atan(0.5 * w / scene.focal_pixels) * 180.0 / k_pi, 0, 0);
    set_camera_metadata(final_image.specmod(),
        2.0 * std::atan(0.5 * w / scene.focal_pixels) * 180.0 / k_pi, 0, 0);
    stage(1.0);
    return true;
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
        auto f = [](std::string name, std::string def, double lo, double hi, std::string help) {
            ParamDesc p;
            p.name = std::move(name);
            p.type = ParamType::Float;
            p.default_value = std::move(def);
            p.min_value = lo;
            p.max_value = hi;
            p.help = std::move(help);
            return p;
        };
        auto list = [](std::string name, std::string def, int n, std::string help) {
            ParamDesc p;
            p.name = std::move(name);
            p.type = ParamType::FloatList;
            p.default_value = std::move(def);
            p.list_size = n;
            p.help = std::move(help);
            return p;
        };
        auto integer
            = [](std::string name, std::string def, double lo, double hi, std::string help) {
                  ParamDesc p;
                  p.name = std::move(name);
                  p.type = ParamType::Int;
                  p.default_value = std::move(def);
                  p.min_value = lo;
                  p.max_value = hi;
                  p.help = std::move(help);
                  return p;
              };
        d.params = {
            f("black_below", "0.25", 0, 1, "template value below which a pixel is black (fog)"),
            f("white_above", "0.75", 0, 1,
                "template value above which a pixel is white (clear glass)"),
            f("grey_min_width", "3", 0, 100,
                "grey slivers narrower than this (px, e.g. antialiased edges) become black/white"),
            f("density", "0.45", 0, 0.9,
                "grey: fraction of the grey area covered by droplet strokes"),
            list("radius", "2,14", 2, "grey: droplet radius range min,max in pixels (log-uniform)"),
            f("elongation", "0.2", 0, 2, "grey: ellipse stretch e, semi-axes r(1+e·u), r/(1+e·u)"),
            f("gap", "1.5", 0, 1000, "grey: clear distance kept between droplet strokes, pixels"),
            integer(
                "max_droplets", "20000", 0, 1e8, "grey: refuse densities that need more droplets"),
            f("aspect", "0.5", 0.01, 5, "droplet peak height / d_max (StrokeToHeightfield)"),
            f("exponent", "4", 0.1, 100, "n of the profile g^(1/n) (StrokeToHeightfield)"),
            f("smooth", "1", 0, 100,
                "Gaussian σ of the height field, pixels (StrokeToHeightfield)"),
            f("fog_density", "0.35", 0, 0.99,
                "black: fraction of the black area covered by tiny dots"),
            f("dot_size", "0.7", 0.3, 8, "black: dot radius in pixels"),
            f("gloss_window", "9", 0, 1000,
                "black: Gaussian width measuring the local dot density, pixels"),
            f("fog_blur", "41", 0, 2000,
                "black: blur width (oiiotool --blur W) where the gloss map is 1"),
            f("fog_veil", "0.3", 0, 1,
                "black: fraction of scattered fog_color light where the gloss is 1"),
            list("fog_color", "0.22,0.23,0.25", 3, "black: scene-linear colour of the fog veil"),
            f("hfov", "0", 0, 179,
                "horizontal field of view, degrees (0: dfx:hfov, EXIF, else 50 mm)"),
            f("glass_distance", "0.6", 1e-4, 1e6, "camera to glass, metres"),
            f("background_distance", "4", 0, 1e9, "glass to background plane, metres"),
            f("ior", "1.333", 1, 3, "index of refraction of the droplets"),
            list("key_dir", "-0.45,0.55,1", 3,
                "direction towards the key light, camera space (+Z = behind camera)"),
            list("key_color", "6,5.8,5.5", 3, "key light radiance (scene-linear)"),
            f("key_size", "4", 0.1, 90, "key light angular radius, degrees"),
            list("fill_dir", "0.6,-0.25,1", 3, "direction towards the fill light, camera space"),
            list("fill_color", "0,0,0", 3, "fill light radiance (scene-linear; 0 = off)"),
            f("fill_size", "10", 0.1, 90, "fill light angular radius, degrees"),
            list("room", "0.02,0.02,0.025", 3,
                "uniform radiance of the room seen in reflections / past TIR"),
            [] {
                ParamDesc p;
                p.name = "env";
                p.type = ParamType::String;
                p.default_value = "";
                p.help = "lat-long panorama file for the room instead of `room` (camera looks at "
                         "its seam, -Z)";
                return p;
            }(),
            f("env_scale", "1", 0, 1e6, "multiplier of the env panorama"),
            f("env_yaw", "0", -360, 360, "rotation of the env panorama about +Y, degrees"),
            integer("samples", "3", 1, 16, "sub-pixel samples per axis on droplet pixels"),
            integer("seed", "1", 0, 2147483647, "random seed (droplets, dots, sub-pixel jitter)"),
        };
        return d;
    }();
    return d;
}

GlassTemplateSettings
GlassTemplateOp::default_settings()
{
    static const GlassTemplateOp op;
    GlassTemplateSettings s;
    std::string error;
    settings_from_params(Params(&op.decl()), s, error);
    return s;
}

bool
GlassTemplateOp::settings_from_params(const Params& p, GlassTemplateSettings& s, std::string& error)
{
    s.black_below = p.get_float("black_below");
    s.white_above = p.get_float("white_above");
    s.grey_min_width = p.get_float("grey_min_width");
    s.droplets.coverage = p.get_float("density");
    const std::vector<float> radius = p.get_floats("radius");
    if (radius.size() != 2) {
        error = "radius needs two values min,max";
        return false;
    }
    s.droplets.radius_min = radius[0];
    s.droplets.radius_max = radius[1];
    s.droplets.elongation = p.get_float("elongation");
    s.droplets.gap = p.get_float("gap");
    s.max_droplets = size_t(std::max(0, p.get_int("max_droplets")));
    s.heightfield.aspect = p.get_float("aspect");
    s.heightfield.n = p.get_float("exponent");
    s.heightfield.sigma = p.get_float("smooth");
    s.fog.density = p.get_float("fog_density");
    s.fog.dot_radius = p.get_float("dot_size");
    s.fog.window = p.get_float("gloss_window");
    s.fog_blur = p.get_float("fog_blur");
    s.fog_veil = p.get_float("fog_veil");
    const std::vector<float> fc = p.get_floats("fog_color");
    const std::vector<float> kd = p.get_floats("key_dir");
    const std::vector<float> kc = p.get_floats("key_color");
    const std::vector<float> room = p.get_floats("room");
    if (fc.size() != 3 || kd.size() != 3 || kc.size() != 3 || room.size() != 3) {
        error = "fog_color, key_dir, key_color and room need three values each";
        return false;
    }
    s.fog_color = Imath::V3f(fc[0], fc[1], fc[2]);
    const Imath::V3d key(kd[0], kd[1], kd[2]);
    if (!(key.length() > 0)) {
        error = "key_dir must not be the zero vector";
        return false;
    }
    s.scene.key_direction = key.normalized();
    s.scene.key_radiance = Imath::V3f(kc[0], kc[1], kc[2]);
    s.scene.room_radiance = Imath::V3f(room[0], room[1], room[2]);
    s.scene.key_radius_degrees = p.get_float("key_size");
    const std::vector<float> fd = p.get_floats("fill_dir");
    const std::vector<float> fcol = p.get_floats("fill_color");
    if (fd.size() != 3 || fcol.size() != 3 || !(Imath::V3d(fd[0], fd[1], fd[2]).length() > 0)) {
        error = "fill_dir and fill_color need three values each, fill_dir not zero";
        return false;
    }
    s.scene.fill_direction = Imath::V3d(fd[0], fd[1], fd[2]).normalized();
    s.scene.fill_radiance = Imath::V3f(fcol[0], fcol[1], fcol[2]);
    s.scene.fill_radius_degrees = p.get_float("fill_size");
    s.scene.environment_scale = p.get_float("env_scale");
    s.scene.environment_yaw_degrees = p.get_float("env_yaw");
    s.hfov_degrees = p.get_float("hfov");
    s.scene.glass_distance = p.get_float("glass_distance");
    s.scene.background_distance = p.get_float("background_distance");
    s.scene.ior = p.get_float("ior");
    s.scene.samples_per_axis = p.get_int("samples");
    s.seed = uint64_t(p.get_int("seed"));
    return true;
}

bool
GlassTemplateOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    GlassTemplateSettings settings;
    std::string error;
    if (!settings_from_params(params, settings, error))
        return ctx.fail(error);
    const ImageBuf& templ = *inputs[0].image;
    const ImageBuf& background = *inputs[1].image;
    Item environment;
    const std::string env_path = params.get_string("env");
    if (!env_path.empty()) {
        if (!ctx.color)
            return ctx.fail("env=" + env_path + ": no colour configuration to read it with");
        if (!read_item(env_path, *ctx.color, "", environment, &error)
            || !ensure_scene_linear(environment, *ctx.color, &error, ctx.nthreads))
            return ctx.fail("env=" + env_path + ": " + error);
        const ImageSpec& es = environment.image->spec();
        if (es.width != 2 * es.height)
            ctx.warn(OIIO::Strutil::fmt::format("env={} is {}x{}, not 2:1: read as lat-long anyway",
                env_path, es.width, es.height));
        settings.scene.environment = environment.image.get();
    }
    ImageBuf final_image, passes;
    GlassTemplateReport report;
    const bool ok = glass_template(
        final_image, passes, templ, background, settings, report, error,
        [&](double f) { ctx.report_progress(f); }, ctx.nthreads);
    for (const std::string& w : report.warnings)
        ctx.warn(w);
    if (!ok)
        return ctx.fail(
            "template '" + inputs[0].source + "', background '" + inputs[1].source + "': " + error);
    ctx.info(OIIO::Strutil::fmt::format(
        "regions: {} white, {} grey, {} black pixels; {} droplets placed "
        "({:.0f} asked for)",
        report.white_pixels, report.grey_pixels, report.black_pixels, report.droplets_placed,
        report.droplets_wanted));
    ctx.info(OIIO::Strutil::fmt::format("wall (CPU) seconds: pattern {:.2f} ({:.2f}), height field "
                                        "{:.2f} ({:.2f}), fog {:.2f} ({:.2f}), "
                                        "render {:.2f} ({:.2f})",
        report.seconds_pattern, report.cpu_seconds_pattern, report.seconds_heightfield,
        report.cpu_seconds_heightfield, report.seconds_fog, report.cpu_seconds_fog,
        report.seconds_render, report.cpu_seconds_render));
    Item passes_item = Item::data(std::move(passes), "glasstemplate passes");
    if (report.identity) {
        // Identity is free: the background item itself.
        outputs = { inputs[1], std::move(passes_item) };
        return true;
    }
    outputs
        = { Item::colour(std::move(final_image), inputs[1].colorspace), std::move(passes_item) };
    return true;
}

} // namespace dfx
