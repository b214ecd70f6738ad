// SPDX-License-Identifier: Apache-2.0
// Colour management: one OCIO config per run, found as
//   --colorconfig FILE  >  $OCIO  >  the bundled ocio_configs/dfx/config.ocio.
// Conversions use OIIO's own machinery (ImageBufAlgo::colorconvert and
// ociodisplay) on that config; no per-pixel colour code of our own.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <OpenImageIO/color.h>
#include <OpenImageIO/imagebuf.h>

namespace dfx {

/// CIE xy of R, G, B and white, as EXR's `chromaticities` attribute stores them.
struct Chromaticities {
    float xy[8];
};

class ColorContext {
public:
    /// Load the config. `explicit_path` is --colorconfig (may be empty).
    /// Returns nullptr with `error` set when the chosen config cannot be used.
    static std::unique_ptr<ColorContext> create(
        const std::string& explicit_path, std::string* error);
    /// The bundled config: <prefix>/share/dfx/ocio_configs/dfx/config.ocio (the
    /// prefix libdfx is in, dfx/paths.h), else
    /// the source tree's copy.
    static std::string bundled_config_path();

    ~ColorContext();

    const std::string& config_path() const { return m_path; }
    /// Where the config came from: "--colorconfig", "$OCIO" or "bundled".
    const std::string& config_origin() const { return m_origin; }
    OIIO::ColorConfig& config() const { return *m_config; }

    /// Canonical name of the `scene_linear` role's colour space.
    const std::string& scene_linear() const { return m_scene_linear; }
    /// Resolve a colour-space name, alias or role (case-insensitive, as OCIO
    /// does) to the canonical name; empty when the config has no such space.
    std::string resolve(const std::string& name) const;
    bool is_data(const std::string& colorspace) const;
    std::vector<std::string> colorspace_names() const;
    std::string default_display() const;
    std::string default_view(const std::string& display) const;

    /// `dst = convert(src)` between two colour spaces of this config.
    bool convert(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, const std::string& from,
        const std::string& to, std::string* error, int nthreads = 0) const;
    /// `dst = display/view(src)` for PNG/JPEG output. Empty display or view
    /// means the config's default.
    bool to_display(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, const std::string& from,
        const std::string& display, const std::string& view, std::string* error,
        int nthreads = 0) const;

    /// The CIE xy of a space's primaries and white (EXR `chromaticities`):
    /// from its Color Interop Forum id when it has one (name or alias:
    /// lin_rec709_scene, lin_ap1_scene, lin_ap0_scene, ...), else, for a
    /// linear space, from its matrix to a space whose primaries are known
    /// (docs/design.md §16). False for data spaces and spaces whose
    /// transform is not a 3×3 matrix away from such a space.
    bool chromaticities(const std::string& colorspace, Chromaticities& out) const;
    /// The Color Interop Forum id of a space ("lin_rec709_scene", ...) when its
    /// name or one of its aliases is one, "data" for data spaces, else empty
    /// (a studio space "Linear" has no id, and none is invented).
    std::string interop_id(const std::string& colorspace) const;
    /// The config's space for a Color Interop Forum id it does not list: for
    /// a linear id (lin_ap1_scene, ...) the linear space with its primaries;
    /// empty otherwise.
    std::string interop_to_config(const std::string& interop) const;
    /// True when the transform from `colorspace` to scene_linear is a 3×3
    /// matrix (a scene-linear space: lin_rec709, ACEScg, ACES2065-1, XYZ).
    bool is_linear(const std::string& colorspace) const;
    /// The linear colour space of this config whose primaries and white are
    /// `c`, compared as Bradford-adapted RGB→XYZ(D65) matrices: every element
    /// within `k_chromaticity_tolerance`. Among several matches scene_linear
    /// wins, else the first in the config. Empty when none matches;
    /// `distance` (optional) is the smallest max-element difference found.
    std::string identify(const Chromaticities& c, double* distance = nullptr) const;
    /// Largest element difference of the adapted RGB→XYZ matrices for which
    /// two sets of chromaticities name the same space: 0.002. Measured on
    /// Rec.709: a shift of 0.002 in red x (0.0014), 0.001 in green y
    /// (0.0015) or 0.0005 in white x (0.0016) is within; Rec.709 vs P3-D65
    /// differ by 0.093, AP1 with ACES white vs with D65 white by 0.006.
    static constexpr double k_chromaticity_tolerance = 0.002;

private:
    ColorContext() = default;
    bool linear_matrix(const std::string& from, const std::string& to, double m[9]) const;
    struct Impl;
    std::unique_ptr<Impl> m_impl;
    std::unique_ptr<OIIO::ColorConfig> m_config;
    std::string m_path, m_origin, m_scene_linear;
};

} // namespace dfx
