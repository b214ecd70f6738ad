// SPDX-License-Identifier: Apache-2.0
#include "droplet_pattern.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imagebufalgo_util.h>

#include <dfx/blur.h>
#include <dfx/constants.h>

using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::ROI;

namespace dfx {
namespace glass {

RegionMap
classify_template(const ImageBuf& templ, float black_below, float white_above)
{
    RegionMap map;
    const ImageSpec& spec = templ.spec();
    map.width = spec.width;
    map.height = spec.height;
    map.region.assign(size_t(spec.width) * spec.height, k_white);
    map.value.assign(map.region.size(), 1.0f);
    const int nch = spec.nchannels;
    std::vector<float> pixels(size_t(spec.width) * spec.height * nch);
    templ.get_pixels(ROI(spec.x, spec.x + spec.width, spec.y, spec.y + spec.height, 0, 1, 0, nch),
        OIIO::TypeFloat, pixels.data());
    for (size_t p = 0; p < map.region.size(); ++p) {
        const float* px = &pixels[p * nch];
        const float v = nch >= 3 ? float(k_rec709_luminance[0]) * px[0]
                + float(k_rec709_luminance[1]) * px[1] + float(k_rec709_luminance[2]) * px[2]
                                 : px[0];
        uint8_t r = k_white;
        if (!std::isfinite(v))
            r = k_white;
        else if (v < black_below)
            r = k_black;
        else if (v <= white_above)
            r = k_grey;
        map.region[p] = r;
        map.value[p] = v;
        ++map.count[r];
    }
    return map;
}

size_t
remove_thin_grey(RegionMap& regions, float min_width, float split, int nthreads)
{
    namespace IBA = OIIO::ImageBufAlgo;
    if (min_width < 2.0f || regions.count[k_grey] == 0)
        return 0;
    const int side = 2 * int(min_width / 2) + 1;
    ImageBuf grey(ImageSpec(regions.width, regions.height, 1, OIIO::TypeFloat));
    float* g = static_cast<float*>(grey.localpixels());
    for (size_t p = 0; p < regions.region.size(); ++p)
        g[p] = regions.region[p] == k_grey ? 1.0f : 0.0f;
    // Opening = dilate(erode(mask)). Whatever erode assumes outside the frame,
    // a border pixel of a region at least `side` wide is restored by the
    // dilation of the interior pixels within side/2 of it.
    ImageBuf eroded = IBA::erode(grey, side, side, {}, nthreads);
    ImageBuf opened = IBA::dilate(eroded, side, side, {}, nthreads);
    const float* o = static_cast<const float*>(opened.localpixels());
    size_t changed = 0;
    for (size_t p = 0; p < regions.region.size(); ++p)
        if (regions.region[p] == k_grey && o[p] < 0.5f) {
            const uint8_t r = regions.value[p] < split ? k_black : k_white;
            regions.region[p] = r;
            --regions.count[k_grey];
            ++regions.count[r];
            ++changed;
        }
    return changed;
}

double
mean_stroke_area(const DropletPatternSettings& s)
{
    // a·b = r², so E[π a b] = π E[r²]; for r log-uniform on [r0, r1]
    // E[r²] = (r1² − r0²) / (2 ln(r1/r0)).
    const double r0 = s.radius_min, r1 = s.radius_max;
    const double mean_r2
        = (r1 > r0 * (1 + 1e-9)) ? (r1 * r1 - r0 * r0) / (2.0 * std::log(r1 / r0)) : r0 * r0;
    return k_pi * mean_r2;
}

double
expected_droplet_count(const DropletPatternSettings& s, size_t grey_pixels)
{
    return s.coverage * double(grey_pixels) / mean_stroke_area(s);
}

std::vector<DropletStroke>
place_droplet_strokes(const RegionMap& regions, const DropletPatternSettings& s,
    size_t target_count, size_t max_attempts)
{
    std::vector<DropletStroke> kept;
    if (target_count == 0 || regions.count[k_grey] == 0)
        return kept;
    // The grey pixels, in scanline order: candidate centres are drawn from them.
    std::vector<uint32_t> grey;
    grey.reserve(regions.count[k_grey]);
    for (size_t p = 0; p < regions.region.size(); ++p)
        if (regions.region[p] == k_grey)
            grey.push_back(uint32_t(p));

    // A uniform grid of cells of the largest bounding diameter + gap: two
    // strokes can only conflict when their cells are neighbours.
    const double max_a = s.radius_max * (1.0 + s.elongation);
    const double cell = std::max(1.0, 2.0 * max_a + s.gap);
    const int gw = int(std::ceil(regions.width / cell)) + 1;
    const int gh = int(std::ceil(regions.height / cell)) + 1;
    std::vector<std::vector<uint32_t>> grid(size_t(gw) * gh);
    kept.reserve(target_count);

    const double log_r0 = std::log(double(s.radius_min));
    const double log_r1 = std::log(double(std::max(s.radius_max, s.radius_min)));
    for (size_t k = 0; k < max_attempts && kept.size() < target_count; ++k) {
        const uint64_t pick = hash_counter(s.seed, k_stream_droplet_pixel, k) % grey.size();
        const uint32_t p = grey[pick];
        DropletStroke d;
        d.x = float(p % regions.width + hash01(s.seed, k_stream_droplet_jitter_x, k));
        d.y = float(p / regions.width + hash01(s.seed, k_stream_droplet_jitter_y, k));
        const double r
            = std::exp(log_r0 + (log_r1 - log_r0) * hash01(s.seed, k_stream_droplet_radius, k));
        const double stretch = 1.0 + s.elongation * hash01(s.seed, k_stream_droplet_elongation, k);
        d.a = float(r * stretch);
        d.b = float(r / stretch);
        d.angle = float(k_pi * hash01(s.seed, k_stream_droplet_angle, k));
        // Poisson-disc test on bounding circles.
        const int cx = int(d.x / cell), cy = int(d.y / cell);
        bool clear = true;
        for (int gy = std::max(0, cy - 1); clear && gy <= std::min(gh - 1, cy + 1); ++gy)
            for (int gx = std::max(0, cx - 1); clear && gx <= std::min(gw - 1, cx + 1); ++gx)
                for (uint32_t other : grid[size_t(gy) * gw + gx]) {
                    const DropletStroke& o = kept[other];
                    const double min_dist = d.a + o.a + s.gap;
                    const double dx = d.x - o.x, dy = d.y - o.y;
                    if (dx * dx + dy * dy < min_dist * min_dist) {
                        clear = false;
                        break;
                    }
                }
        if (!clear)
            continue;
        grid[size_t(cy) * gw + cx].push_back(uint32_t(kept.size()));
        kept.push_back(d);
    }
    return kept;
}

ImageBuf
rasterize_strokes(const RegionMap& regions, const std::vector<DropletStroke>& strokes)
{
    ImageBuf out(ImageSpec(regions.width, regions.height, 1, OIIO::TypeFloat));
    OIIO::ImageBufAlgo::zero(out);
    float* px = static_cast<float*>(out.localpixels());
    for (const DropletStroke& d : strokes) {
        const double c = std::cos(d.angle), s = std::sin(d.angle);
        const int x0 = std::max(0, int(std::floor(d.x - d.a))),
                  x1 = std::min(regions.width - 1, int(std::ceil(d.x + d.a)));
        const int y0 = std::max(0, int(std::floor(d.y - d.a))),
                  y1 = std::min(regions.height - 1, int(std::ceil(d.y + d.a)));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                // Pixel centre in the stroke's frame; inside the ellipse?
                const double dx = x + 0.5 - d.x, dy = y + 0.5 - d.y;
                const double u = (c * dx + s * dy) / d.a, v = (-s * dx + c * dy) / d.b;
                if (u * u + v * v <= 1.0 && regions.at(x, y) == k_grey) // T_g ⊙ P_g
                    px[size_t(y) * regions.width + x] = 1.0f;
            }
    }
    return out;
}

ImageBuf
fog_dots(const RegionMap& regions, const FogSettings& s, int nthreads)
{
    ImageBuf out(ImageSpec(regions.width, regions.height, 1, OIIO::TypeFloat));
    const double r = s.dot_radius;
    // Boolean model: covered fraction 1 − exp(−q π r²) = density.
    const double density = std::min(0.999, double(s.density));
    const double q = std::min(1.0, -std::log1p(-density) / (k_pi * r * r));
    const int reach = int(std::ceil(r + 0.5));
    const int w = regions.width, h = regions.height;
    float* px = static_cast<float*>(out.localpixels());
    OIIO::ImageBufAlgo::parallel_image(out.roi(), OIIO::paropt(nthreads), [&](ROI tile) {
        for (int y = tile.ybegin; y < tile.yend; ++y)
            for (int x = tile.xbegin; x < tile.xend; ++x) {
                float value = 0.0f;
                if (regions.at(x, y) == k_black && density > 0) {
                    for (int j = y - reach; j <= y + reach && value == 0.0f; ++j)
                        for (int i = x - reach; i <= x + reach; ++i) {
                            // The candidate of pixel (i, j) (outside the frame too,
                            // so the pattern has no border effect).
                            const uint64_t index
                                = uint64_t(uint32_t(j + 65536)) << 32 | uint32_t(i + 65536);
                            if (hash01(s.seed, k_stream_fog_dot, index) >= q)
                                continue;
                            const double cx = i + hash01(s.seed, k_stream_fog_dot_x, index);
                            const double cy = j + hash01(s.seed, k_stream_fog_dot_y, index);
                            const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
                            if (dx * dx + dy * dy <= r * r) {
                                value = 1.0f;
                                break;
                            }
                        }
                }
                px[size_t(y) * w + x] = value;
            }
    });
    (void)h;
    return out;
}

ImageBuf
gloss_map(const ImageBuf& dots, const RegionMap& regions, const FogSettings& s, int nthreads)
{
    namespace IBA = OIIO::ImageBufAlgo;
    ImageBuf local;
    if (s.window > 1.0f) {
        // Separable normalised Gaussian (OIIO kernel: σ = width/4).
        gaussian_blur_image(local, dots, s.window, {}, nthreads);
    } else {
        local.copy(dots);
    }
    ImageBuf out(ImageSpec(regions.width, regions.height, 1, OIIO::TypeFloat));
    const float scale = s.density > 0 ? 1.0f / (k_gloss_saturation * s.density) : 0.0f;
    const float* in = static_cast<const float*>(local.localpixels());
    float* px = static_cast<float*>(out.localpixels());
    for (size_t p = 0; p < regions.region.size(); ++p)
        px[p] = regions.region[p] == k_black ? std::clamp(in[p] * scale, 0.0f, 1.0f) : 0.0f;
    return out;
}

} // namespace glass
} // namespace dfx
