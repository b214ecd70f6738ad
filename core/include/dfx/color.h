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

    /// Chromaticities for well-known spaces (Rec.709/sRGB primaries, ACES AP0,
    /// AP1); false for spaces whose primaries the config does not tell us.
    bool chromaticities(const std::string& colorspace, Chromaticities& out) const;
    /// A Color Interop Forum style id ("lin_rec709_scene", ...) when known,
    /// else the canonical colour-space name. The bundled config lists these ids
    /// as aliases, so they resolve again on read.
    std::string interop_id(const std::string& colorspace) const;

private:
    ColorContext() = default;
    struct Impl;
    std::unique_ptr<Impl> m_impl;
    std::unique_ptr<OIIO::ColorConfig> m_config;
    std::string m_path, m_origin, m_scene_linear;
};

} // namespace dfx
