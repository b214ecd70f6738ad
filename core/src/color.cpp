// SPDX-License-Identifier: Apache-2.0
#include <dfx/color.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <limits>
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
    // The source's primaries no longer describe the pixels.
    if (ok)
        dst.specmod().erase_attribute("chromaticities");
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

/// Color Interop Forum ids with the primaries and white they stand for.
struct InteropSpace {
    const char* id;
    bool has_chromaticities;
    Chromaticities chroma;
};

constexpr Chromaticities k_rec709
    = { { 0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f } };
constexpr Chromaticities k_ap1
    = { { 0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f } };
constexpr Chromaticities k_ap0
    = { { 0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.0770f, 0.32168f, 0.33767f } };
constexpr Chromaticities k_rec2020
    = { { 0.708f, 0.292f, 0.170f, 0.797f, 0.131f, 0.046f, 0.3127f, 0.3290f } };
constexpr Chromaticities k_p3d65
    = { { 0.680f, 0.320f, 0.265f, 0.690f, 0.150f, 0.060f, 0.3127f, 0.3290f } };
// XYZ as RGB: X, Y, Z are the primaries and (1, 1, 1) is the equal-energy white.
constexpr Chromaticities k_xyz
    = { { 1.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 1.0f / 3.0f, 1.0f / 3.0f } };

const InteropSpace k_interop_spaces[] = {
    { "lin_rec709_scene", true, k_rec709 },
    { "lin_ap1_scene", true, k_ap1 },
    { "lin_ap0_scene", true, k_ap0 },
    { "lin_rec2020_scene", true, k_rec2020 },
    { "lin_p3d65_scene", true, k_p3d65 },
    { "lin_ciexyzd65_scene", true, k_xyz },
    { "srgb_rec709_scene", true, k_rec709 },
    { "g22_rec709_scene", true, k_rec709 },
    { "g18_rec709_scene", true, k_rec709 },
    { "srgb_ap1_scene", true, k_ap1 },
    { "g22_ap1_scene", true, k_ap1 },
    { "srgb_p3d65_scene", true, k_p3d65 },
    { "srgb_rec709_display", true, k_rec709 },
    { "g24_rec709_display", true, k_rec709 },
    { "srgb_p3d65_display", true, k_p3d65 },
    { "data", false, {} },
};

const InteropSpace*
find_interop(const std::string& id)
{
    for (const InteropSpace& s : k_interop_spaces)
        if (OIIO::Strutil::iequals(id, s.id))
            return &s;
    return nullptr;
}

using M3 = std::array<double, 9>; // row-major 3×3

M3
mul(const M3& a, const M3& b)
{
    M3 c {};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k)
                c[3 * i + j] += a[3 * i + k] * b[3 * k + j];
    return c;
}

bool
inverse(const M3& m, M3& out)
{
    const double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
        + m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (!(std::fabs(det) > 1e-12))
        return false;
    out = { (m[4] * m[8] - m[5] * m[7]) / det, (m[2] * m[7] - m[1] * m[8]) / det,
        (m[1] * m[5] - m[2] * m[4]) / det, (m[5] * m[6] - m[3] * m[8]) / det,
        (m[0] * m[8] - m[2] * m[6]) / det, (m[2] * m[3] - m[0] * m[5]) / det,
        (m[3] * m[7] - m[4] * m[6]) / det, (m[1] * m[6] - m[0] * m[7]) / det,
        (m[0] * m[4] - m[1] * m[3]) / det };
    return true;
}

std::array<double, 3>
xyz_of(double x, double y)
{
    return { x / y, 1.0, (1.0 - x - y) / y };
}

std::array<double, 3>
apply3(const M3& m, const std::array<double, 3>& v)
{
    return { m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2] };
}

/// RGB → XYZ of primaries and white c (SMPTE RP 177): the columns are the
/// primaries' XYZ scaled so that RGB (1, 1, 1) is the white with Y = 1.
bool
rgb_to_xyz(const Chromaticities& c, M3& out)
{
    // XYZ as RGB: X and Z have Y = 0 and no xyY form; the matrix is I.
    if (std::equal(c.xy, c.xy + 8, k_xyz.xy)) {
        out = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
        return true;
    }
    for (int k = 1; k < 8; k += 2)
        if (!(std::fabs(c.xy[k]) > 1e-9))
            return false;
    M3 p {};
    for (int col = 0; col < 3; ++col) {
        const auto v = xyz_of(c.xy[2 * col], c.xy[2 * col + 1]);
        for (int row = 0; row < 3; ++row)
            p[3 * row + col] = v[size_t(row)];
    }
    M3 p_inv;
    if (!inverse(p, p_inv))
        return false;
    const auto s = apply3(p_inv, xyz_of(c.xy[6], c.xy[7]));
    for (int row = 0; row < 3; ++row)
        for (int col = 0; col < 3; ++col)
            p[3 * row + col] *= s[size_t(col)];
    out = p;
    return true;
}

/// RGB → XYZ adapted to D65 with the Bradford transform (the adaptation the
/// ACES and studio configs use), so spaces of different whites compare.
bool
adapted_rgb_to_xyz(const Chromaticities& c, M3& out)
{
    static const M3 bradford
        = { 0.8951, 0.2664, -0.1614, -0.7502, 1.7135, 0.0367, 0.0389, -0.0685, 1.0296 };
    M3 m, bradford_inv;
    if (!rgb_to_xyz(c, m) || !inverse(bradford, bradford_inv))
        return false;
    const auto cone_src = apply3(bradford, xyz_of(c.xy[6], c.xy[7]));
    const auto cone_dst = apply3(bradford, xyz_of(0.3127, 0.3290));
    M3 scale {};
    for (int k = 0; k < 3; ++k)
        scale[size_t(4 * k)] = cone_dst[size_t(k)] / cone_src[size_t(k)];
    out = mul(mul(mul(bradford_inv, scale), bradford), m);
    return true;
}

/// xy of the columns of an RGB → XYZ matrix and of its white (1, 1, 1).
bool
chromaticities_of(const M3& m, Chromaticities& out)
{
    for (int col = 0; col < 4; ++col) {
        double v[3];
        for (int row = 0; row < 3; ++row)
            v[row] = col < 3 ? m[size_t(3 * row + col)]
                             : m[size_t(3 * row)] + m[size_t(3 * row + 1)] + m[size_t(3 * row + 2)];
        const double sum = v[0] + v[1] + v[2];
        if (!(std::fabs(sum) > 1e-12))
            return false;
        out.xy[2 * col] = float(v[0] / sum);
        out.xy[2 * col + 1] = float(v[1] / sum);
    }
    return true;
}

} // namespace

bool
ColorContext::linear_matrix(const std::string& from, const std::string& to, double m[9]) const
{
    // The transform is linear when it maps the unit vectors to columns and
    // every other probe (scaled, summed, negative) to the same combination.
    try {
        OCIO::ConstCPUProcessorRcPtr cpu
            = m_impl->ocio->getProcessor(from.c_str(), to.c_str())->getDefaultCPUProcessor();
        float e[3][3] = { { 1, 0, 0 }, { 0, 1, 0 }, { 0, 0, 1 } };
        for (auto& v : e)
            cpu->applyRGB(v);
        for (int row = 0; row < 3; ++row)
            for (int col = 0; col < 3; ++col)
                m[3 * row + col] = e[col][row];
        const float probes[3][3] = { { 0.25f, 4.0f, 0.5f }, { -0.5f, 0.125f, 2.0f }, { 0, 0, 0 } };
        for (const auto& probe : probes) {
            float v[3] = { probe[0], probe[1], probe[2] };
            cpu->applyRGB(v);
            for (int row = 0; row < 3; ++row) {
                const double expected
                    = m[3 * row] * probe[0] + m[3 * row + 1] * probe[1] + m[3 * row + 2] * probe[2];
                if (!(std::fabs(v[row] - expected) <= 1e-4 * (1.0 + std::fabs(expected))))
                    return false;
            }
        }
        return true;
    } catch (const OCIO::Exception&) {
        return false;
    }
}

bool
ColorContext::is_linear(const std::string& colorspace) const
{
    double m[9];
    const std::string name = resolve(colorspace);
    return !name.empty() && !is_data(name) && linear_matrix(name, m_scene_linear, m);
}

std::string
ColorContext::interop_id(const std::string& colorspace) const
{
    const std::string name = resolve(colorspace);
    if (name.empty())
        return {};
    if (is_data(name))
        return "data";
    try {
        OCIO::ConstColorSpaceRcPtr cs = m_impl->ocio->getColorSpace(name.c_str());
        if (find_interop(name))
            return find_interop(name)->id;
        for (size_t k = 0; cs && k < cs->getNumAliases(); ++k)
            if (const InteropSpace* s = find_interop(cs->getAlias(k)))
                return s->id;
    } catch (const OCIO::Exception&) {
    }
    return {};
}

bool
ColorContext::chromaticities(const std::string& colorspace, Chromaticities& out) const
{
    const std::string name = resolve(colorspace);
    if (name.empty() || is_data(name))
        return false;
    if (const InteropSpace* s = find_interop(interop_id(name))) {
        if (!s->has_chromaticities)
            return false;
        out = s->chroma;
        return true;
    }
    // No id: a linear space a matrix away from a space with an id (the
    // cie_xyz_d65_interchange role, scene_linear, or any other with an id)
    // has the primaries of that matrix, adapted to the anchor's white.
    // The interchange roles are anchors by definition (OCIO 2.1 roles).
    std::vector<std::pair<std::string, Chromaticities>> anchors
        = { { "cie_xyz_d65_interchange", k_xyz }, { "aces_interchange", k_ap0 } };
    std::vector<std::string> names = colorspace_names();
    names.insert(names.begin(), m_scene_linear);
    for (const std::string& n : names)
        if (const InteropSpace* s = find_interop(interop_id(n)))
            if (s->has_chromaticities)
                anchors.emplace_back(n, s->chroma);
    for (const auto& [anchor_name, anchor_chroma] : anchors) {
        const std::string anchor = resolve(anchor_name);
        if (anchor == name) { // an interchange role's own space
            out = anchor_chroma;
            return true;
        }
        if (anchor.empty())
            continue;
        // The anchor's own RGB → XYZ, then this space → anchor.
        M3 anchor_to_xyz, to_anchor;
        if (!rgb_to_xyz(anchor_chroma, anchor_to_xyz)
            || !linear_matrix(name, anchor, to_anchor.data()))
            continue;
        return chromaticities_of(mul(anchor_to_xyz, to_anchor), out);
    }
    return false;
}

std::string
ColorContext::interop_to_config(const std::string& interop) const
{
    const InteropSpace* s = find_interop(interop);
    if (!s || !s->has_chromaticities || !OIIO::Strutil::istarts_with(s->id, "lin_"))
        return {};
    return identify(s->chroma);
}

std::string
ColorContext::identify(const Chromaticities& c, double* distance) const
{
    M3 target;
    if (distance)
        *distance = std::numeric_limits<double>::infinity();
    if (!adapted_rgb_to_xyz(c, target))
        return {};
    std::vector<std::string> names = colorspace_names();
    // scene_linear first: it wins among equal spaces.
    names.insert(names.begin(), m_scene_linear);
    for (const std::string& n : names) {
        const std::string name = resolve(n);
        Chromaticities own;
        M3 m;
        if (name.empty() || !is_linear(name) || !chromaticities(name, own)
            || !adapted_rgb_to_xyz(own, m))
            continue;
        double worst = 0;
        for (size_t k = 0; k < 9; ++k)
            worst = std::max(worst, std::fabs(m[k] - target[k]));
        if (distance)
            *distance = std::min(*distance, worst);
        if (worst <= k_chromaticity_tolerance)
            return name;
    }
    return {};
}

} // namespace dfx
