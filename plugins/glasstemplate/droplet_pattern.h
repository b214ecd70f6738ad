// SPDX-License-Identifier: Apache-2.0
// GlassTemplate, the 2-D half (paper §7, Fig. 14): splitting a hand-drawn
// template into black / grey / white sub-templates T_b, T_g, T_w, the random
// droplet-stroke pattern P_g for the grey regions (Poisson-disc placement,
// then the Hadamard product T_g ⊙ P_g) and the random tiny dots of the black
// regions that become the gloss map.
//
// Every random number is counter-based: hash(seed, stream, index), so the
// pattern is the same for a seed whatever the thread count.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

namespace dfx {
namespace glass {

// ---------------------------------------------------------------------------
// Counter-based random numbers (SplitMix64 finaliser, Steele et al. 2014).
// ---------------------------------------------------------------------------
inline uint64_t
mix64(uint64_t z)
{
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
inline uint64_t
hash_counter(uint64_t seed, uint64_t stream, uint64_t index)
{
    return mix64(mix64(mix64(seed) ^ (stream * 0xD1B54A32D192ED03ull)) ^ index);
}
/// Uniform in [0, 1) from (seed, stream, index).
inline double
hash01(uint64_t seed, uint64_t stream, uint64_t index)
{
    return double(hash_counter(seed, stream, index) >> 11) * (1.0 / 9007199254740992.0);
}

/// Streams, so different uses of one seed never share numbers.
enum Stream : uint64_t {
    k_stream_droplet_pixel = 1,
    k_stream_droplet_jitter_x,
    k_stream_droplet_jitter_y,
    k_stream_droplet_radius,
    k_stream_droplet_elongation,
    k_stream_droplet_angle,
    k_stream_fog_dot,
    k_stream_fog_dot_x,
    k_stream_fog_dot_y,
    k_stream_subpixel_x,
    k_stream_subpixel_y,
};

// ---------------------------------------------------------------------------
// Template regions
// ---------------------------------------------------------------------------
enum Region : uint8_t { k_white = 0, k_grey = 1, k_black = 2 };

struct RegionMap {
    int width = 0, height = 0;
    std::vector<uint8_t> region; ///< row-major, one Region per pixel
    std::vector<float> value; ///< the template value v of each pixel
    size_t count[3] = { 0, 0, 0 };
    uint8_t at(int x, int y) const { return region[size_t(y) * width + x]; }
};

/// Classify every pixel of a (data, float) template by its value v: the
/// luminance 0.2126 R + 0.7152 G + 0.0722 B of the first three channels, or
/// channel 0 when there are fewer: v < black_below → black, v > white_above
/// → white, otherwise grey. Values are the stored code values (a template is
/// data, never colour-converted). Non-finite values count as white.
RegionMap classify_template(const OIIO::ImageBuf& templ, float black_below, float white_above);

/// Remove grey slivers narrower than `min_width` pixels (the antialiased rim of
/// a black/white edge would otherwise grow a line of droplets): grey pixels not
/// covered by the morphological opening of the grey mask with a square of
/// odd side 2⌊min_width/2⌋+1 become black if v < split, else white. Returns
/// the number of pixels reassigned. min_width < 2 does nothing.
size_t remove_thin_grey(RegionMap& regions, float min_width, float split, int nthreads = 0);

// ---------------------------------------------------------------------------
// Grey regions: droplet strokes
// ---------------------------------------------------------------------------
struct DropletPatternSettings {
    float coverage = 0.45f; ///< target fraction of the grey area covered by strokes
    float radius_min = 2.0f; ///< pixels
    float radius_max = 14.0f; ///< pixels
    float elongation = 0.2f; ///< ellipses: semi-axes r(1+e·u), r/(1+e·u), u ∈ [0,1)
    float gap = 1.5f; ///< minimum clear distance between strokes, pixels
    uint64_t seed = 1;
};

struct DropletStroke {
    float x, y; ///< centre, continuous pixel coordinates
    float a, b; ///< semi-axes (a ≥ b), pixels
    float angle; ///< radians, of the a axis from +x (image x right, y down)
};

/// Mean stroke area E[π a b] = π E[r²] for r log-uniform in [r0, r1].
double mean_stroke_area(const DropletPatternSettings& settings);
/// Droplets the settings ask for over `grey_pixels` pixels of grey:
/// coverage · grey_pixels / mean_stroke_area.
double expected_droplet_count(const DropletPatternSettings& settings, size_t grey_pixels);

/// Poisson-disc (dart-throwing) placement of non-overlapping strokes whose
/// centres lie on grey pixels: candidate k draws a grey pixel, a sub-pixel
/// offset, a log-uniform radius, an elongation and an angle from
/// hash(seed, stream, k); it is kept when its bounding circle stays `gap`
/// pixels clear of every kept stroke. Stops at `target_count` strokes or after
/// `max_attempts` candidates (sequential, so deterministic).
std::vector<DropletStroke> place_droplet_strokes(const RegionMap& regions,
    const DropletPatternSettings& settings, size_t target_count, size_t max_attempts);

/// The stroke image T_g ⊙ P_g: 1 where a pixel centre lies inside a stroke
/// and on a grey pixel, else 0. One float channel, size of `regions`.
OIIO::ImageBuf rasterize_strokes(
    const RegionMap& regions, const std::vector<DropletStroke>& strokes);

// ---------------------------------------------------------------------------
// Black regions: tiny dots → gloss map
// ---------------------------------------------------------------------------
struct FogSettings {
    float density = 0.35f; ///< fraction of the black area covered by dots
    float dot_radius = 0.7f; ///< pixels
    float window = 9.0f; ///< width of the Gaussian window measuring dot density, pixels
    uint64_t seed = 1;
};

/// Dot image T_b ⊙ D: dot centres are a Boolean model, one candidate per pixel
/// with probability q = −ln(1 − density)/(π r²) (so the covered fraction is
/// `density`), jittered inside its pixel; a black pixel is 1 when a dot centre
/// lies within `dot_radius` of its centre. Computed per pixel in parallel.
OIIO::ImageBuf fog_dots(const RegionMap& regions, const FogSettings& settings, int nthreads = 0);

/// Gloss map G ∈ [0, 1]: the local dot density ρ_local (the dot image
/// filtered by a normalised Gaussian of width `window`, OIIO's kernel) relative
/// to the nominal density, G = clamp(ρ_local / (k_gloss_saturation · density),
/// 0, 1), then ⊙ T_b so there is no fog outside black regions.
OIIO::ImageBuf gloss_map(const OIIO::ImageBuf& dots, const RegionMap& regions,
    const FogSettings& settings, int nthreads = 0);
/// Local density at which the gloss map saturates, as a fraction of the
/// nominal density (half: the interior of a black region is fully fogged
/// although the measured density fluctuates around its nominal value).
constexpr float k_gloss_saturation = 0.5f;

} // namespace glass
} // namespace dfx
