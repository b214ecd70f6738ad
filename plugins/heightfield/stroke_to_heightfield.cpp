// SPDX-License-Identifier: Apache-2.0
#include "stroke_to_heightfield.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imagebufalgo.h>

#include <dfx/blur.h>
#include <dfx/layouts.h>

#include "edt.h"

using OIIO::ImageBuf;
using OIIO::ROI;

namespace dfx {

const ParamTable<HeightfieldSettings>&
heightfield_params()
{
    using S = HeightfieldSettings;
    static const auto table
        = ParamTable<S>()
              .add("n", &S::n, "profile exponent (root: h = H g^(1/n))", 0.05, 64)
              .add("profile", &S::profile,
                  { { "root", HeightProfile::Root }, { "literal", HeightProfile::Literal } },
                  "root: h = H g^(1/n) (flatter with larger n); literal: h = H g^n")
              .add("aspect", &S::aspect, "peak height / d_max of each droplet", 0.0, 10.0)
              .add("sigma", &S::sigma, "Gaussian sigma in pixels (0 = none)", 0.0, 50.0)
              .add("threshold", &S::threshold, "stroke value above which a pixel is droplet", 0.0,
                  1.0)
              .add("min_area", &S::min_area,
                  "components with fewer pixels are removed (with a warning)", 0, 1e9)
              .add("max_area", &S::max_area,
                  "a component with more pixels is an error (memory bound downstream)", 1, 1e12);
    return table;
}

namespace {

// The report in words.
void
add_warnings(HeightfieldResult& result, const HeightfieldSettings& options)
{
    const HeightfieldReport& report = result.report;
    if (report.non_binary > 0)
        result.warnfmt("the stroke image is not binary ({} pixels strictly between 0 and 1): "
                       "thresholded at {}",
            report.non_binary, options.threshold);
    if (report.removed_small > 0)
        result.warnfmt("{} stroke component(s) of fewer than min_area={} pixels (e.g. one-pixel "
                       "strokes) removed: they would give droplets under a pixel tall",
            report.removed_small, options.min_area);
    if (report.touching_border > 0)
        result.warnfmt("{} droplet(s) touch the image border; the border counts as background, "
                       "so they are cut flat there",
            report.touching_border);
    if (report.droplets == 0)
        result.info("no strokes: empty height field (no droplets)");
    result.infofmt("{} droplets, largest {} pixels, largest d_max {:.2f} px", report.droplets,
        report.largest_area, report.largest_d_max);
}

} // namespace

bool
stroke_to_heightfield(HeightfieldResult& result, const ImageBuf& strokes_in,
    const HeightfieldSettings& options, ROI roi, int nthreads)
{
    HeightfieldReport& report = result.report;
    report = HeightfieldReport();
    ImageBuf& dst = result.heightfield;
    ImageBuf cropped;
    if (roi.defined() && strokes_in.initialized() && roi != strokes_in.roi()) {
        roi.chbegin = 0, roi.chend = strokes_in.nchannels();
        if (!OIIO::ImageBufAlgo::crop(cropped, strokes_in, roi))
            return result.fail_from(cropped, "StrokeToHeightfield: ");
    }
    const ImageBuf& strokes = cropped.initialized() ? cropped : strokes_in;
    const OIIO::ImageSpec& in_spec = strokes.spec();
    const int width = in_spec.width, height = in_spec.height;
    if (!strokes.initialized() || width <= 0 || height <= 0 || in_spec.nchannels < 1) {
        result.errorfmt("StrokeToHeightfield: the stroke image is empty");
        return false;
    }
    if (double(width) * height > k_heightfield_max_pixels) {
        result.errorfmt("StrokeToHeightfield: the stroke image is {}x{} = {:.1f} Mpixels, above "
                        "the limit of {:.0f} Mpixels (memory is about 30 bytes per pixel)",
            width, height, double(width) * height / 1e6, k_heightfield_max_pixels / 1e6);
        return false;
    }
    const auto progress = [&](double f) {
        if (options.progress)
            options.progress(f);
    };
    const size_t npix = size_t(width) * height;

    // 1. Threshold: mean of the first ≤ 3 channels (a white stroke is 1).
    const int nch = std::min(3, in_spec.nchannels);
    std::vector<float> pixels(npix * size_t(in_spec.nchannels));
    strokes.get_pixels(strokes.roi(), OIIO::TypeFloat, pixels.data());
    std::vector<uint8_t> mask(npix);
    for (size_t i = 0; i < npix; ++i) {
        float v = 0.0f;
        for (int c = 0; c < nch; ++c)
            v += pixels[i * in_spec.nchannels + c];
        v /= float(nch);
        if (v > 1e-6f && v < 1.0f - 1e-6f)
            ++report.non_binary;
        mask[i] = v > options.threshold ? 1 : 0;
    }
    pixels.clear();
    pixels.shrink_to_fit();

    // 2. Components (8-connected); drop those under min_area, refuse huge ones.
    std::vector<int32_t> labels;
    const int count = label_components(mask.data(), width, height, labels);
    std::vector<long long> area(size_t(count) + 1, 0);
    std::vector<uint8_t> touches(size_t(count) + 1, 0);
    for (size_t i = 0; i < npix; ++i)
        if (labels[i]) {
            ++area[size_t(labels[i])];
            const int x = int(i % width), y = int(i / width);
            if (x == 0 || y == 0 || x == width - 1 || y == height - 1)
                touches[size_t(labels[i])] = 1;
        }
    std::vector<int32_t> new_id(size_t(count) + 1, 0);
    int kept = 0;
    for (int c = 1; c <= count; ++c) {
        if (double(area[size_t(c)]) > options.max_area) {
            result.errorfmt("StrokeToHeightfield: stroke component {} has {} pixels, more than "
                            "max_area={:.0f} (an inverted or unthresholded stroke image?); raise "
                            "max_area or fix the strokes",
                c, area[size_t(c)], options.max_area);
            return false;
        }
        if (area[size_t(c)] < options.min_area) {
            ++report.removed_small;
            continue;
        }
        new_id[size_t(c)] = ++kept;
        report.touching_border += touches[size_t(c)];
        report.largest_area = std::max(report.largest_area, area[size_t(c)]);
    }
    for (size_t i = 0; i < npix; ++i) {
        labels[i] = new_id[size_t(labels[i])];
        mask[i] = labels[i] ? 1 : 0;
    }
    report.droplets = kept;
    progress(0.1);

    // 3. Exact EDT (FH, double), border = background.
    std::vector<double> squared;
    squared_distance_transform(mask.data(), width, height, squared, nthreads);
    progress(0.5);

    // 4. Per component: d_max, then h = H g^(1/n) or H g^n with H = aspect d_max.
    std::vector<double> d_max(size_t(kept) + 1, 0.0);
    for (size_t i = 0; i < npix; ++i)
        if (labels[i])
            d_max[size_t(labels[i])] = std::max(d_max[size_t(labels[i])], squared[i]);
    for (double& d : d_max) {
        d = std::sqrt(d);
        report.largest_d_max = std::max(report.largest_d_max, d);
    }
    const bool literal = options.profile == HeightProfile::Literal;
    const double exponent = literal ? double(options.n) : 1.0 / double(options.n);
    std::vector<float> field(npix, 0.0f);
    for (size_t i = 0; i < npix; ++i)
        if (labels[i]) {
            const double dm = d_max[size_t(labels[i])];
            const double g = std::sqrt(squared[i]) / dm; // in (0, 1]
            field[i] = float(options.aspect * dm * std::pow(g, exponent));
        }
    squared.clear();
    squared.shrink_to_fit();
    progress(0.6);

    // 5. Gaussian σ, then the Hadamard product with the mask (paper: I'_g = I_g ⊙ I_s).
    gaussian_blur(field, width, height, options.sigma, nthreads);
    for (size_t i = 0; i < npix; ++i)
        if (!mask[i])
            field[i] = 0.0f;
    progress(0.9);

    // 6. Output: height,label.
    OIIO::ImageSpec spec(width, height, 2, OIIO::TypeFloat);
    spec.x = in_spec.x;
    spec.y = in_spec.y;
    spec.full_x = in_spec.full_x;
    spec.full_y = in_spec.full_y;
    spec.full_width = in_spec.full_width;
    spec.full_height = in_spec.full_height;
    spec.channelnames = k_heightfield_layout.channel_names();
    spec.attribute("dfx:height_units", "pixels");
    spec.attribute("dfx:heightfield_profile", literal ? "literal" : "root");
    spec.attribute("dfx:heightfield_n", options.n);
    spec.attribute("dfx:heightfield_aspect", options.aspect);
    spec.attribute("dfx:heightfield_sigma", options.sigma);
    spec.attribute("dfx:droplets", kept);
    dst.reset(spec);
    std::vector<float> out(npix * 2);
    for (size_t i = 0; i < npix; ++i) {
        out[2 * i] = field[i];
        out[2 * i + 1] = float(labels[i]);
    }
    dst.set_pixels(dst.roi(), OIIO::TypeFloat, out.data());
    progress(1.0);
    add_warnings(result, options);
    return true;
}

HeightfieldResult
stroke_to_heightfield(
    const ImageBuf& strokes, const HeightfieldSettings& settings, ROI roi, int nthreads)
{
    HeightfieldResult result;
    if (!stroke_to_heightfield(result, strokes, settings, roi, nthreads) && !result.has_error())
        result.errorfmt("StrokeToHeightfield: failed");
    return result;
}

// ---------------------------------------------------------------------------
// The operator
// ---------------------------------------------------------------------------

const OpDecl&
StrokeToHeightfieldOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "StrokeToHeightfield";
        d.verb = "heightfield";
        d.help = "Droplet strokes (white) -> height field of resting droplets + component labels";
        d.description
            = "Paper §5.2. mask = stroke > threshold (mean of the first 3 channels; a non-binary\n"
              "image is thresholded with a warning). d = exact Euclidean distance transform\n"
              "(Felzenszwalb-Huttenlocher, double; distance between pixel centres to the nearest\n"
              "background pixel; the image border counts as background). Per 8-connected\n"
              "component: g = d/d_max, H = aspect*d_max, h = H*g^(1/n) (profile=root: the larger "
              "n\n"
              "the flatter, bun-shaped droplet) or h = H*g^n (profile=literal). Then a separable\n"
              "Gaussian of sigma pixels and the Hadamard product with the mask.\n"
              "Output: channels height,label (height in pixels, dfx:height_units=\"pixels\";\n"
              "label = component id, 0 = background).\n"
              "Stack: strokes --heightfield  (pops the stroke image, pushes the height field).\n"
              "Limits: image <= 64 Mpixels; a component above max_area pixels is an error;\n"
              "components under min_area pixels (one-pixel strokes) are removed with a warning.";
        d.inputs = { { "strokes", PortKind::Data, "binary stroke image, white = droplet" } };
        d.outputs = { { "heightfield", PortKind::Data, "channels height,label" } };
        d.params = heightfield_params().declarations();
        return d;
    }();
    return d;
}

bool
StrokeToHeightfieldOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    HeightfieldSettings settings;
    if (!heightfield_params().parse(params, settings, ctx))
        return false;
    settings.progress = ctx.progress;
    HeightfieldResult result = stroke_to_heightfield(*inputs[0].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx, "input 'strokes' ('" + inputs[0].source + "'): "))
        return false;
    outputs = { Item::data(std::move(result.heightfield), "--heightfield") };
    return true;
}

} // namespace dfx
