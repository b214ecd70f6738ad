// SPDX-License-Identifier: Apache-2.0
// The image layouts that travel between operators, one definition each
// (docs/design.md §2). A layout is a list of channel names in the order an
// operator writes them; a reader finds each channel by name, so any order and
// extra channels are accepted on input.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

namespace dfx {

/// A fixed list of channel names and what it is called in messages.
template <size_t N> struct ImageLayout {
    const char* name; ///< e.g. "PROXY"
    const char* made_by; ///< the verb that writes it, e.g. "--proxy"
    std::array<const char*, N> channels;

    static constexpr size_t size() { return N; }
    /// The names as OIIO wants them for ImageSpec::channelnames.
    std::vector<std::string> channel_names() const
    {
        return std::vector<std::string>(channels.begin(), channels.end());
    }
    /// "N.X,N.Y,...": the list as it is quoted in messages.
    std::string joined() const
    {
        std::string out;
        for (size_t k = 0; k < N; ++k)
            out += (k ? "," : "") + std::string(channels[k]);
        return out;
    }
};

/// PROXY (ProxyGeometry): unit world normal N, world position P (metres),
/// coverage A ∈ [0, 1]; N = P = 0 where A = 0. Camera in dfx:hfov/pitch/roll.
inline constexpr ImageLayout<7> k_proxy_layout { "PROXY", "--proxy",
    { "N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A" } };
/// Indices into k_proxy_layout.channels.
enum ProxyChannel : int {
    k_proxy_nx = 0,
    k_proxy_ny,
    k_proxy_nz,
    k_proxy_px,
    k_proxy_py,
    k_proxy_pz,
    k_proxy_coverage
};

/// SOLVE (MaterialStrokeSolve): albedo texture for every proxy pixel, the
/// specular k and stroke albedo on stroke pixels, the stroke mask, and for every
/// proxy pixel the sky term the solve used (docs/design.md §6.6): `sky.V`, the
/// cosine-weighted open-sky fraction V (C_p = π·V; 1 with Cmodel=hemisphere, and
/// (1 + n·up)/2 with skydome), and `bounce.R/G/B`, the irradiance R the other proxy
/// surfaces send (0 without interreflection). The albedo texture satisfies
/// photo = (albedo/π)·(E_sun·max(n·l,0) + π·V·L_env + R): a re-render of the proxy
/// reproduces the photo when it uses the same V and R. The lights ride as metadata
/// (dfx:Esun, dfx:Lenv, dfx:sundir, dfx:Cmodel).
inline constexpr ImageLayout<12> k_solve_layout { "SOLVE", "--strokesolve",
    { "albedo.R", "albedo.G", "albedo.B", "specular.k", "stroke.mask", "stroke_albedo.R",
        "stroke_albedo.G", "stroke_albedo.B", "sky.V", "bounce.R", "bounce.G", "bounce.B" } };
enum SolveChannel : int {
    k_solve_albedo_r = 0,
    k_solve_albedo_g,
    k_solve_albedo_b,
    k_solve_specular,
    k_solve_stroke_mask,
    k_solve_stroke_albedo_r,
    k_solve_stroke_albedo_g,
    k_solve_stroke_albedo_b,
    k_solve_sky_visibility,
    k_solve_bounce_r,
    k_solve_bounce_g,
    k_solve_bounce_b
};

/// HEIGHTFIELD (StrokeToHeightfield): droplet height in pixels along the
/// proxy normal (dfx:height_units = "pixels") and the component label (0 =
/// background).
inline constexpr ImageLayout<2> k_heightfield_layout { "HEIGHTFIELD", "--heightfield",
    { "height", "label" } };
enum HeightfieldChannel : int { k_heightfield_height = 0, k_heightfield_label };

/// Droplet coverage M (DropletRender → DifferentialComposite): one channel.
inline constexpr ImageLayout<1> k_coverage_layout { "M", "--dropletrender", { "A" } };

/// DropletRender's compositor passes (plugins/dropletrender/README.md
/// "Passes"): premultiplied droplet colour and coverage, the light ratio and
/// the additive remainder that rebuild the composite exactly,
///   final = droplets over (photo · relight + delta),
/// the sun-shadow fraction and caustic radiance (for grading), and the
/// droplet id (0: none; k: input mesh k − 1, listed in dfx:droplet_ids).
inline constexpr ImageLayout<15> k_render_passes_layout {
    "RENDER PASSES", "--dropletrender:passes=",
    { "droplets.R", "droplets.G", "droplets.B", "droplets.A", "relight.R", "relight.G", "relight.B",
        "delta.R", "delta.G", "delta.B", "shadow.Y", "caustic.R", "caustic.G", "caustic.B", "id" }
};

/// GlassTemplate's passes: droplet coverage, gloss map, fog dots, height
/// (pixels), region code (0 white, 1 grey, 2 black).
inline constexpr ImageLayout<5> k_glass_passes_layout { "GLASS PASSES", "--glasstemplate",
    { "droplet.A", "gloss.Y", "fog.dots", "height", "region" } };

/// Find every channel of `layout` in `spec` by name. On success `index[k]` is
/// the channel of layout.channels[k]. On failure `error` names the first
/// missing channel, the expected layout and the verb that makes it.
template <size_t N>
bool
find_layout_channels(const OIIO::ImageSpec& spec, const ImageLayout<N>& layout,
    std::array<int, N>& index, std::string* error)
{
    for (size_t k = 0; k < N; ++k) {
        index[k] = spec.channelindex(layout.channels[k]);
        if (index[k] < 0) {
            if (error)
                *error = std::string("has no channel '") + layout.channels[k] + "' (expected the "
                    + layout.name + " layout " + layout.joined() + " from " + layout.made_by + ")";
            return false;
        }
    }
    return true;
}

} // namespace dfx
