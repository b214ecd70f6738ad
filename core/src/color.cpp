// SPDX-License-Identifier: Apache-2.0
#include <dfx/color.h>

#include <cstdlib>
#include <filesystem>

#include <OpenColorIO/OpenColorIO.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/strutil.h>

#include <dfx/paths.h>

namespace OCIO = OCIO_NAMESPACE;
namespace fs = std::filesystem;

namespace dfx {

struct ColorContext::Impl {
    OCIO::ConstConfigRcPtr ocio;
};

ColorContext::~ColorContext() = default;

std::string
ColorContext::bundled_config_path()
{
    const std::string prefix = install_prefix();
    if (!prefix.empty()) {
        const fs::path installed
            = fs::path(prefix) / "share" / "dfx" / "ocio_configs" / "dfx" / "config.ocio";
        std::error_code ec;
        if (fs::exists(installed, ec))
            return installed.string();
    }
    return DFX_SOURCE_OCIO_CONFIG;
}

std::unique_ptr<ColorContext>
ColorContext::create(const std::string& explicit_path, std::string* error)
{
    std::unique_ptr<ColorContext> ctx(new ColorContext);
    ctx->m_impl.reset(new Impl);
    const char* env = std::getenv("OCIO");
    if (!explicit_path.empty()) {
        ctx->m_path = explicit_path;
        ctx->m_origin = "--colorconfig";
    } else if (env && *env) {
        ctx->m_path = env;
        ctx->m_origin = "$OCIO";
    } else {
        ctx->m_path = bundled_config_path();
        ctx->m_origin = "bundled";
    }
    std::error_code ec;
    if (!fs::exists(ctx->m_path, ec)) {
        if (error)
            *error
                = "colour config '" + ctx->m_path + "' (from " + ctx->m_origin + ") does not exist";
        return nullptr;
    }
    // OCIO throws on a bad config; catch it here and turn it into a message.
    try {
        ctx->m_impl->ocio = OCIO::Config::CreateFromFile(ctx->m_path.c_str());
        ctx->m_impl->ocio->validate();
    } catch (const OCIO::Exception& e) {
        if (error)
            *error = "colour config '" + ctx->m_path + "' (from " + ctx->m_origin
                + ") is not valid: " + e.what();
        return nullptr;
    }
    ctx->m_config.reset(new OIIO::ColorConfig(ctx->m_path));
    if (ctx->m_config->has_error()) {
        if (error)
            *error = "colour config '" + ctx->m_path + "': " + ctx->m_config->geterror();
        return nullptr;
    }
    ctx->m_scene_linear = ctx->resolve("scene_linear");
    if (ctx->m_scene_linear.empty()) {
        if (error)
            *error = "colour config '" + ctx->m_path + "' has no scene_linear role";
        return nullptr;
    }
    return ctx;
}

std::string
ColorContext::resolve(const std::string& name) const
{
    if (name.empty())
        return {};
    try {
        // getColorSpace() resolves names, aliases and roles, case-insensitively.
        OCIO::ConstColorSpaceRcPtr cs = m_impl->ocio->getColorSpace(name.c_str());
        if (cs)
            return cs->getName();
    } catch (const OCIO::Exception&) {
    }
    return {};
}

bool
ColorContext::is_data(const std::string& colorspace) const
{
    try {
        OCIO::ConstColorSpaceRcPtr cs = m_impl->ocio->getColorSpace(colorspace.c_str());
        return cs && cs->isData();
    } catch (const OCIO::Exception&) {
        return false;
    }
}

std::vector<std::string>
ColorContext::colorspace_names() const
{
    return m_config->getColorSpaceNames();
}

std::string
ColorContext::default_display() const
{
    const char* d = m_config->getDefaultDisplayName();
    return d ? d : "";
}

std::string
ColorContext::default_view(const std::string& display) const
{
    const char* v = m_config->getDefaultViewName(display);
    return v ? v : "";
}

bool
ColorContext::convert(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, const std::string& from,
    const std::string& to, std::string* error, int nthreads) const
{
    if (resolve(from) == resolve(to)) {
        if (&dst != &src)
            dst.copy(src, OIIO::TypeFloat);
        return true;
    }
    // Colour channels only: alpha and extra channels stay as they are.
    bool ok = OIIO::ImageBufAlgo::colorconvert(
        dst, src, from, to, /*unpremult=*/true, "", "", m_config.get(), {}, nthreads);
    if (!ok && error)
        *error = "cannot convert from '" + from + "' to '" + to + "': " + dst.geterror();
    return ok;
}

bool
ColorContext::to_display(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, const std::string& from,
    const std::string& display, const std::string& view, std::string* error, int nthreads) const
{
    const std::string d = display.empty() ? default_display() : display;
    const std::string v = view.empty() ? default_view(d) : view;
    bool ok = OIIO::ImageBufAlgo::ociodisplay(
        dst, src, d, v, from, "", /*unpremult=*/true, "", "", m_config.get(), {}, nthreads);
    if (!ok && error)
        *error = "cannot apply display '" + d + "' view '" + v + "' from '" + from
            + "': " + dst.geterror();
    return ok;
}

namespace {

struct KnownSpace {
    const char* interop_id;
    Chromaticities chroma;
};

constexpr Chromaticities k_rec709
    = { { 0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f } };
constexpr Chromaticities k_ap1
    = { { 0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f } };
constexpr Chromaticities k_ap0
    = { { 0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.0770f, 0.32168f, 0.33767f } };

// The bundled config's spaces, by canonical name.
bool
known_space(const std::string& name, KnownSpace& out)
{
    static const std::pair<const char*, KnownSpace> table[] = {
        { "lin_rec709", { "lin_rec709_scene", k_rec709 } },
        { "srgb_texture", { "srgb_rec709_scene", k_rec709 } },
        { "rec709_g22", { "g22_rec709_scene", k_rec709 } },
        { "acescg", { "lin_ap1_scene", k_ap1 } },
        { "aces2065_1", { "lin_ap0_scene", k_ap0 } },
        { "srgb_display", { "srgb_rec709_display", k_rec709 } },
    };
    for (const auto& entry : table)
        if (name == entry.first) {
            out = entry.second;
            return true;
        }
    return false;
}

} // namespace

bool
ColorContext::chromaticities(const std::string& colorspace, Chromaticities& out) const
{
    KnownSpace k;
    if (!known_space(resolve(colorspace), k))
        return false;
    out = k.chroma;
    return true;
}

std::string
ColorContext::interop_id(const std::string& colorspace) const
{
    const std::string name = resolve(colorspace);
    if (is_data(name))
        return "data";
    KnownSpace k;
    return known_space(name, k) ? k.interop_id : name;
}

} // namespace dfx
