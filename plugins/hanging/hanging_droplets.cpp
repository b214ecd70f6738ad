// SPDX-License-Identifier: Apache-2.0
#include "hanging_droplets.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <dfx/constants.h>

#include <OpenImageIO/strutil.h>

#include <dfx/budget.h>
#include <dfx/image_io.h>

#ifdef DFX_HAVE_JSON
#include <nlohmann/json.hpp>
#endif

namespace fs = std::filesystem;

namespace dfx {

using OIIO::Strutil::fmt::format;

namespace {

bool
check_placement(const HangingPlacement& p, const std::string& where, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = where + ": " + why;
        return false;
    };
    if (!std::isfinite(p.x) || !std::isfinite(p.y))
        return fail("x and y must be finite numbers");
    if (!(p.radius > 0.0) || !std::isfinite(p.radius))
        return fail(format("radius = {} must be a positive number of pixels", p.radius));
    // Beyond this the vertices overflow float (1e308 gave 'inf' vertices) long
    // before anything sensible: a droplet larger than any image is a typo.
    if (p.radius > k_max_hanging_radius_px)
        return fail(format("radius = {} pixels is larger than the {} pixels allowed", p.radius,
            k_max_hanging_radius_px));
    if (!(p.volume >= 0.0) || !std::isfinite(p.volume))
        return fail(format("volume = {} must be a positive number of mm³", p.volume));
    if (!(p.epsilon >= 1.0 && p.epsilon <= 2.0))
        return fail(format("epsilon = {} is outside [1, 2]", p.epsilon));
    if (p.slices < 3 || p.slices > 1024 || p.levels < 1 || p.levels > 1024)
        return fail(
            format("m = {} must be in [3, 1024] and n = {} in [1, 1024]", p.slices, p.levels));
    return true;
}

// A CSV header: every field a column name.
bool
is_header(const std::vector<std::string>& tokens)
{
    static const char* names[] = { "x", "y", "radius", "r", "epsilon", "eps", "m", "n" };
    for (const std::string& t : tokens) {
        const std::string lower = OIIO::Strutil::lower(t);
        if (std::find(std::begin(names), std::end(names), lower) == std::end(names))
            return false;
    }
    return !tokens.empty();
}

// CSV or inline: one placement per line (or per ';'), numbers separated by ','
// or whitespace; '#' starts a comment; a first line with letters is a header.
bool
parse_text(const std::string& text, const std::string& name, const HangingPlacement& defaults,
    std::vector<HangingPlacement>& out, std::string* error)
{
    std::string normalised = text;
    for (char& c : normalised)
        if (c == ';')
            c = '\n';
    // UTF-16 (NUL bytes) or binary: say so rather than parse garbage.
    for (size_t k = 0; k < text.size(); ++k) {
        const unsigned char c = static_cast<unsigned char>(text[k]);
        if (c == 0 || (c < 0x20 && c != '\n' && c != '\r' && c != '\t')) {
            if (error)
                *error = format(
                    "'{}' is not text: byte 0x{:02x} at offset {} (UTF-16 or a binary "
                    "file? placements are ASCII or UTF-8 lines x,y,radius[,epsilon[,m,n]])",
                    name, unsigned(c), k);
            return false;
        }
    }
    std::istringstream lines(normalised);
    std::string line;
    int line_no = 0;
    bool seen_header = false;
    while (std::getline(lines, line)) {
        ++line_no;
        const auto hash = line.find('#');
        if (hash != std::string::npos)
            line.resize(hash);
        std::string cleaned = line;
        for (char& c : cleaned)
            if (c == ',' || c == '\t')
                c = ' ';
        if (OIIO::Strutil::strip(cleaned).empty())
            continue;
        std::istringstream fields(cleaned);
        std::vector<double> v;
        std::vector<std::string> tokens;
        std::string token;
        bool numeric = true;
        while (fields >> token) {
            tokens.push_back(token);
            double d = 0;
            if (!param_text::parse_number(token, d))
                numeric = false;
            v.push_back(d);
        }
        const std::string where = format("'{}' line {}", name, line_no);
        if (!numeric) {
            // A header names the columns; any other text is an error, not a
            // file of zero droplets.
            if (out.empty() && !seen_header && is_header(tokens)) {
                seen_header = true;
                continue;
            }
            if (error)
                *error = where + ": '" + line
                    + "' is not a list of numbers (x, y, radius[, epsilon[, m, n]])";
            return false;
        }
        if (v.size() < 3 || v.size() > 6 || v.size() == 5) {
            if (error)
                *error = where
                    + format(": needs x, y, radius[, epsilon[, m, n]], got {} numbers", v.size());
            return false;
        }
        HangingPlacement p = defaults;
        p.x = v[0];
        p.y = v[1];
        p.radius = v[2];
        if (v.size() >= 4)
            p.epsilon = v[3];
        if (v.size() == 6) {
            long long m = 0, n = 0;
            if (!param_text::parse_integer(tokens[4], m) || !param_text::parse_integer(tokens[5], n)
                || m < 0 || n < 0 || m > 1024 || n > 1024) {
                if (error)
                    *error = where + ": m = " + tokens[4] + " and n = " + tokens[5]
                        + " must be whole numbers, m in [3, 1024] and n in [1, 1024]";
                return false;
            }
            p.slices = int(m);
            p.levels = int(n);
        }
        if (!check_placement(p, where, error))
            return false;
        out.push_back(p);
    }
    return true;
}

#ifdef DFX_HAVE_JSON
bool
parse_json(const std::string& text, const std::string& name, const HangingPlacement& defaults,
    std::vector<HangingPlacement>& out, std::string* error)
{
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text);
    } catch (const std::exception& e) {
        if (error)
            *error = "'" + name + "' is not valid JSON: " + e.what();
        return false;
    }
    const nlohmann::json* list = &doc;
    if (doc.is_object()) {
        if (!doc.contains("droplets") || !doc["droplets"].is_array()) {
            if (error)
                *error = "'" + name + "': expected an array of placements or {\"droplets\": [...]}";
            return false;
        }
        list = &doc["droplets"];
    }
    if (!list->is_array()) {
        if (error)
            *error = "'" + name + "': expected an array of placements";
        return false;
    }
    for (size_t k = 0; k < list->size(); ++k) {
        const nlohmann::json& e = (*list)[k];
        const std::string where = format("'{}' entry {}", name, k);
        auto number = [&](const char* key, double& value, bool required) {
            if (!e.contains(key)) {
                if (required && error)
                    *error = where + ": missing \"" + key + "\"";
                return !required;
            }
            if (!e[key].is_number()) {
                if (error)
                    *error = where + ": \"" + key + "\" must be a number";
                return false;
            }
            value = e[key].get<double>();
            return true;
        };
        if (!e.is_object()) {
            if (error)
                *error = where + ": expected an object {\"x\":..,\"y\":..,\"radius\":..}";
            return false;
        }
        // m and n are whole numbers: 2.5 is an error, not a silent 2.
        auto integer = [&](const char* key, int& value) {
            if (!e.contains(key))
                return true;
            const nlohmann::json& j = e[key];
            const bool whole = j.is_number_integer()
                && (j.is_number_unsigned() ? j.get<unsigned long long>() <= 1024
                                           : j.get<long long>() >= 0 && j.get<long long>() <= 1024);
            if (!whole) {
                if (error)
                    *error = where + ": \"" + key + "\" must be a whole number in [0, 1024], got "
                        + j.dump();
                return false;
            }
            value = int(j.get<long long>());
            return true;
        };
        HangingPlacement p = defaults;
        const char* radius_key = e.contains("r") && !e.contains("radius") ? "r" : "radius";
        const bool has_volume = e.contains("volume");
        if (!number("x", p.x, true) || !number("y", p.y, true)
            || !number(radius_key, p.radius, !has_volume) || !number("volume", p.volume, false)
            || !number("epsilon", p.epsilon, false) || !integer("m", p.slices)
            || !integer("n", p.levels))
            return false;
        if (has_volume && !(p.volume > 0)) {
            if (error)
                *error = where + format(": volume = {} must be a positive number of mm³", p.volume);
            return false;
        }
        if (!check_placement(p, where, error))
            return false;
        out.push_back(p);
    }
    return true;
}
#endif

/// Zero placements is a mistake (an empty or garbage file), not zero droplets.
bool
require_some(
    const std::vector<HangingPlacement>& placements, const std::string& name, std::string* error)
{
    if (!placements.empty())
        return true;
    if (error)
        *error = name
            + " holds no placements (expected lines x,y,radius[,epsilon[,m,n]] or a JSON "
              "array of {\"x\":..,\"y\":..,\"radius\":..})";
    return false;
}

} // namespace

namespace {

// y of the plane (p, n) on the vertical line through (x, z); n.y ≠ 0.
double
plane_height(const Imath::V3d& p, const Imath::V3d& n, double x, double z)
{
    return p.y - (n.x * (x - p.x) + n.z * (z - p.z)) / n.y;
}

struct Underside {
    Imath::V3d position, normal;
    double searched = 0; // pixels below the pointed pixel
};

// Walk down the pointed pixel's column, one pixel at a time, up to `search`
// pixels: the first proxy sample whose normal is within max_tilt of straight
// down (world −Y) is the underside. Stops at the proxy's silhouette and at the
// image's bottom edge.
bool
find_underside(const ProxySurface& proxy, const HangingPlacement& p, const HangingSettings& s,
    Underside& found, std::string& why)
{
    const double min_down = std::cos(s.max_tilt * k_pi / 180.0);
    Imath::V3d last_normal(0);
    double last_d = -1;
    const int ix = int(std::floor(p.x));
    for (double d = 0; d <= s.search; d += 1.0) {
        const double py = p.y + d;
        const int iy = int(std::floor(py));
        if (iy >= proxy.height()) {
            why = format("no underside within {} px below: the image ends {:.0f} px below the "
                         "pointed pixel with the surface facing ({:.2f}, {:.2f}, {:.2f})",
                s.search, d, last_normal.x, last_normal.y, last_normal.z);
            return false;
        }
        Imath::V3d pos, nrm;
        if (d == 0 && proxy.coverage(ix, iy) >= s.min_coverage
            && !proxy.sample(p.x, py, pos, nrm, s.min_coverage)) {
            why = format("the proxy is covered at the pointed pixel (coverage {:.2f}) but has no "
                         "usable surface (P or N is zero, or its tangent plane is behind the "
                         "camera)",
                proxy.coverage(ix, iy));
            return false;
        }
        if (proxy.coverage(ix, iy) < s.min_coverage
            || !proxy.sample(p.x, py, pos, nrm, s.min_coverage)) {
            why = format("no underside to hang from: the proxy ends {:.0f} px below the pointed "
                         "pixel and its surface there faces ({:.2f}, {:.2f}, {:.2f}), more than "
                         "max_tilt = {}° from straight down (a plane proxy has no thickness to "
                         "hang from)",
                d, last_normal.x, last_normal.y, last_normal.z, s.max_tilt);
            return false;
        }
        if (-nrm.y >= min_down) {
            found = { pos, nrm, d };
            return true;
        }
        last_normal = nrm;
        last_d = d;
    }
    why = format("no underside within search = {} px below the pointed pixel: the surface there "
                 "faces ({:.2f}, {:.2f}, {:.2f}), more than max_tilt = {}° from straight down",
        s.search, last_normal.x, last_normal.y, last_normal.z, s.max_tilt);
    (void)last_d;
    return false;
}

} // namespace

bool
make_pendant_droplets(HangingResult& out, const std::vector<HangingPlacement>& placements,
    const ProxySurface& proxy, const HangingSettings& settings)
{
    HangingReport& report = out.report;
    const Camera& cam = proxy.camera();
    const double ell = settings.capillary_length * 1e-3;
    const double theta = settings.contact_angle * k_pi / 180.0;
    for (size_t k = 0; k < placements.size(); ++k) {
        const HangingPlacement& p = placements[k];
        const int ix = int(std::floor(p.x)), iy = int(std::floor(p.y));
        if (ix < 0 || iy < 0 || ix >= proxy.width() || iy >= proxy.height()) {
            out.errorfmt("placement {}: the pointed pixel ({}, {}) is outside the {}x{} image", k,
                p.x, p.y, proxy.width(), proxy.height());
            return false;
        }
        if (proxy.coverage(ix, iy) < settings.min_coverage) {
            out.errorfmt("placement {}: the pointed pixel ({}, {}) is off the proxy (coverage "
                         "{:.2f} < min_coverage {})",
                k, p.x, p.y, proxy.coverage(ix, iy), settings.min_coverage);
            return false;
        }
        Underside u;
        std::string why;
        if (!find_underside(proxy, p, settings, u, why)) {
            out.errorfmt("placement {} at ({}, {}): {}", k, p.x, p.y, why);
            return false;
        }
        // Size: volume (mm³) or the equal-volume sphere of `radius` pixels at
        // the attachment's depth.
        const double depth = -apply(cam.camera_from_world, u.position).z;
        const double radius_m = p.radius * settings.radius_scale * cam.pixel_footprint(depth);
        const double volume = p.volume > 0 ? p.volume * 1e-9 * std::pow(settings.radius_scale, 3)
                                           : 4.0 / 3.0 * k_pi * radius_m * radius_m * radius_m;
        std::vector<PendantPoint> profile;
        double apex_radius = 0;
        if (!pendant_for_volume(volume, ell, theta, profile, &apex_radius, &why)) {
            out.errorfmt("placement {} at ({}, {}): {}", k, p.x, p.y, why);
            return false;
        }
        // The solid above a horizontal position: the tangent plane at the
        // attachment, refined on the proxy (the camera ray's hit at the
        // point's pixel, its tangent plane re-intersected with the vertical
        // line) while that hit stays near the point and faces down.
        const double r_eq = std::cbrt(3.0 * volume / (4.0 * k_pi));
        const SurfaceHeight surface = [&](double x, double z, double& y) {
            y = plane_height(u.position, u.normal, x, z);
            for (int it = 0; it < 4; ++it) {
                double px, py;
                Imath::V3d q, nq;
                if (!cam.project(Imath::V3d(x, y, z), px, py)
                    || !proxy.sample(px, py, q, nq, settings.min_coverage) || nq.y > -0.05
                    || (q - Imath::V3d(x, y, z)).length() > 0.25 * r_eq)
                    break;
                const double next = plane_height(q, nq, x, z);
                const bool done = std::abs(next - y) < 1e-12;
                y = next;
                if (done)
                    break;
            }
            return std::isfinite(y);
        };
        // The same free surface continued past the contact angle (towards
        // φ = π, over the top): on an inclined underside the uphill slices
        // meet the solid on it instead of on a vertical wall.
        std::vector<PendantPoint> continued;
        pendant_profile(apex_radius, ell, k_pi - 1e-3, continued);
        if (continued.size() < profile.size())
            continued = profile;
        TriangleMesh mesh;
        if (!build_attached_hanging_mesh(u.position, continued, profile.back().z, surface, p.slices,
                p.levels, settings.cap_rings, mesh, nullptr, &why)) {
            out.errorfmt("placement {}: {}", k, why);
            return false;
        }
        const double bond = (r_eq / ell) * (r_eq / ell);
        report.max_bond = std::max(report.max_bond, bond);
        report.max_search = std::max(report.max_search, u.searched);
        out.infofmt("hanging {}: pointed ({}, {}), underside {:.0f} px below, normal ({:.2f}, "
                    "{:.2f}, {:.2f}), {:.3g} mm³, length {:.3g} mm, Bond number {:.3g}",
            k, p.x, p.y, u.searched, u.normal.x, u.normal.y, u.normal.z, volume * 1e9,
            profile.back().z * 1e3, bond);
        mesh.name = "hanging_" + std::to_string(k);
        out.meshes.push_back(std::move(mesh));
        ++report.made;
    }
    return true;
}

bool
read_hanging_placements(const std::string& source, const HangingPlacement& defaults,
    std::vector<HangingPlacement>& placements, std::string* error)
{
    placements.clear();
    std::error_code ec;
    // An existing name that is not a regular file (a FIFO, a folder) is refused
    // by name, not parsed as inline text nor opened (a FIFO would block).
    if (fs::exists(source, ec) && !fs::is_regular_file(source, ec)) {
        if (error && check_input_file(source, error))
            *error = "cannot read '" + source + "': not a regular file";
        return false;
    }
    if (!fs::is_regular_file(source, ec)) {
        const bool looks_like_file = source.find(".json") != std::string::npos
            || source.find(".csv") != std::string::npos || source.find('/') != std::string::npos;
        if (looks_like_file) {
            if (error)
                *error = "cannot read placements file '" + source + "' (no such file)";
            return false;
        }
        return parse_text(source, "inline placements", defaults, placements, error)
            && require_some(placements, "inline placements", error);
    }
    if (!check_input_file(source, error))
        return false;
    // The text and its parsed copy stay in memory: a file larger than the
    // budget allows is refused before it is read.
    const double file_bytes = double(fs::file_size(source, ec));
    if (!check_memory(4.0 * file_bytes, "reading placements file '" + source + "'", error))
        return false;
    std::ifstream f(source);
    std::stringstream ss;
    ss << f.rdbuf();
    if (!f.good() && !f.eof()) {
        if (error)
            *error = "cannot read placements file '" + source + "'";
        return false;
    }
    const std::string ext = OIIO::Strutil::lower(fs::path(source).extension().string());
    if (ext == ".json") {
#ifdef DFX_HAVE_JSON
        return parse_json(ss.str(), source, defaults, placements, error)
            && require_some(placements, "'" + source + "'", error);
#else
        if (error)
            *error = "JSON placements need nlohmann_json at build time; use a .csv file";
        return false;
#endif
    }
    return parse_text(ss.str(), source, defaults, placements, error)
        && require_some(placements, "'" + source + "'", error);
}

double
hanging_meshes_bytes(const std::vector<HangingPlacement>& placements)
{
    // Per droplet: m·n + 1 vertices (position + normal, 24 bytes), about 2·m·n
    // triangles (12 bytes), m crease edges and contact vertices (12 bytes).
    double bytes = 0;
    for (const HangingPlacement& p : placements) {
        const double mn = double(p.slices) * double(p.levels);
        bytes += 24.0 * (mn + 1.0) + 24.0 * mn + 12.0 * double(p.slices) + sizeof(TriangleMesh);
    }
    return bytes;
}

HangingPlacement
default_placement(const HangingSettings& settings)
{
    HangingPlacement p;
    p.epsilon = settings.epsilon;
    p.slices = settings.m;
    p.levels = settings.n;
    return p;
}

const ParamTable<HangingSettings>&
hanging_params()
{
    using S = HangingSettings;
    static const auto table
        = ParamTable<S>()
              .add("placements", &S::placements, "placements file (.json/.csv) or inline list")
              .add("epsilon", &S::epsilon, "default elongation eps for entries without one", 1.0,
                  2.0)
              .add("m", &S::m, "default radial slices", 3, 1024)
              .add("n", &S::n, "default levels", 1, 1024)
              .add("radius_scale", &S::radius_scale, "multiplies every radius", 0.001, 1000)
              .add("min_coverage", &S::min_coverage, "proxy coverage required at the pixel", 0.0,
                  1.0)
              .add("attach", &S::attach,
                  { { "hang", HangingAttach::Hang }, { "surface", HangingAttach::Surface },
                      { "centre", HangingAttach::Centre } },
                  "hang: search down for an underside, pendant drop attached to it; surface / "
                  "centre: the former bell with a flat cap at the pixel (ring touching a wall / "
                  "centred)")
              .add("search", &S::search, "hang: pixels searched below the pointed pixel", 0.0,
                  100000.0)
              .add("max_tilt", &S::max_tilt,
                  "hang: degrees; an underside's normal is within this of straight down", 0.0, 89.0)
              .add("contact_angle", &S::contact_angle,
                  "hang: degrees through the water at the contact line", 10.0, 170.0)
              .add("capillary_length", &S::capillary_length, "hang: mm (water 2.7)", 0.01, 1000.0)
              .add("cap_rings", &S::cap_rings, "hang: rings of the wetted patch", 1, 256);
    return table;
}

bool
make_hanging_droplets(HangingResult& out, const std::vector<HangingPlacement>& placements_display,
    const ProxySurface& proxy, const HangingSettings& settings)
{
    // Pointed pixels are display-window pixels (the photo as shown); the
    // proxy is sampled in its buffer (docs/design.md §1, "Windows").
    std::vector<HangingPlacement> placements = placements_display;
    for (HangingPlacement& p : placements) {
        p.x = proxy.camera().buffer_x(p.x);
        p.y = proxy.camera().buffer_y(p.y);
    }
    HangingReport& report = out.report;
    report = HangingReport();
    std::string why;
    if (!check_memory(hanging_meshes_bytes(placements),
            format("{} hanging droplets", placements.size()), &why)) {
        out.error(why);
        return false;
    }
    const Camera& cam = proxy.camera();
    if (settings.attach == HangingAttach::Hang)
        return make_pendant_droplets(out, placements, proxy, settings);
    for (size_t k = 0; k < placements.size(); ++k) {
        const HangingPlacement& p = placements[k];
        const int ix = int(std::floor(p.x)), iy = int(std::floor(p.y));
        if (ix < 0 || iy < 0 || ix >= proxy.width() || iy >= proxy.height()) {
            out.warnfmt("placement {} at ({}, {}) is outside the {}x{} image: skipped", k, p.x, p.y,
                proxy.width(), proxy.height());
            ++report.skipped;
            continue;
        }
        Imath::V3d attach, normal;
        if (proxy.coverage(ix, iy) < settings.min_coverage) {
            out.warnfmt("placement {} at ({}, {}) is outside the proxy (coverage {:.2f} < {}): "
                        "skipped",
                k, p.x, p.y, proxy.coverage(ix, iy), settings.min_coverage);
            ++report.skipped;
            continue;
        }
        if (!proxy.sample(p.x, p.y, attach, normal, settings.min_coverage)) {
            out.warnfmt("placement {} at ({}, {}): the proxy is covered there (coverage {:.2f}) "
                        "but has no usable surface (P or N is zero, or its tangent plane is "
                        "behind the camera): skipped",
                k, p.x, p.y, proxy.coverage(ix, iy));
            ++report.skipped;
            continue;
        }
        const double depth = -apply(cam.camera_from_world, attach).z;
        const double r = p.radius * settings.radius_scale * cam.pixel_footprint(depth);
        // Ring centre: on the surface for an underside (horizontal surface);
        // shifted by r along the horizontal part of the normal for a wall, so
        // the ring touches it rather than cutting into it.
        Imath::V3d centre = attach;
        if (settings.attach == HangingAttach::Surface)
            centre += r * Imath::V3d(normal.x, 0.0, normal.z);
        TriangleMesh mesh;
        if (!build_hanging_mesh(centre, r, p.epsilon, p.slices, p.levels, mesh, &why)) {
            out.errorfmt("placement {}: {}", k, why);
            return false;
        }
        mesh.name = "hanging_" + std::to_string(k);
        out.meshes.push_back(std::move(mesh));
        ++report.made;
    }
    return true;
}

bool
hanging_droplets(HangingResult& out, const OIIO::ImageBuf& proxy_image,
    const HangingSettings& settings, OIIO::ROI roi, int nthreads)
{
    if (!require_no_roi(out, roi,
            "HangingDropletGen: a ROI is not supported (placements are pixels of the whole image)"))
        return false;
    ProxySurface proxy;
    std::string why;
    if (!proxy.init(proxy_image, &why)) {
        out.error("input 'proxy': " + why);
        return false;
    }
    std::vector<HangingPlacement> placements;
    if (!read_hanging_placements(
            settings.placements, default_placement(settings), placements, &why)) {
        out.error(why);
        return false;
    }
    if (!make_hanging_droplets(out, placements, proxy, settings))
        return false;
    proxy.to_scene(out.meshes); // the scene's world when the proxy has a camera pose
    out.infofmt("{} hanging droplets from {} placements", out.report.made, placements.size());
    return true;
}

HangingResult
hanging_droplets(
    const OIIO::ImageBuf& proxy_image, const HangingSettings& settings, OIIO::ROI roi, int nthreads)
{
    HangingResult out;
    if (!hanging_droplets(out, proxy_image, settings, roi, nthreads) && !out.has_error())
        out.error("HangingDropletGen: failed");
    return out;
}

const OpDecl&
HangingDropletGenOp::decl() const
{
    static const OpDecl d = [] {
        OpDecl d;
        d.name = "HangingDropletGen";
        d.verb = "hanging";
        d.help = "Hanging droplets attached under the proxy at pointed pixels";
        d.description
            = "attach=hang (default): a placement points at a pixel on the proxy (a stem, an\n"
              "edge). The operator walks down that pixel's column, up to `search` px, to the\n"
              "first proxy point whose normal is within max_tilt of straight down (an underside;\n"
              "near a curved proxy's lower silhouette the normal turns down), and hangs there a\n"
              "Young-Laplace pendant drop (capillary length 2.7 mm, apex at the bottom, axis "
              "along\n"
              "world -Y whatever the normal): x' = cos f, z' = sin f, f' = 2/b - z/l^2 - sin f/x,\n"
              "from the apex to the contact angle (through the water); b is solved for the\n"
              "drop's volume, so bigger drops are longer. Each slice of the profile, continued\n"
              "past the contact angle over the top, is cut where it first meets the proxy (on an\n"
              "incline the drop leans into it, a teardrop), and the top is closed by the wetted\n"
              "patch lying on the proxy: no flat cap. Errors (naming the placement): pixel outside "
              "the\n"
              "image or off the proxy, no underside within `search` (a face-on plane or a plane's\n"
              "cut edge has none), a drop larger than the largest static pendant drop (reported\n"
              "with its Bond number (R/l)^2).\n"
              "attach=surface|centre: the former paper 5.1 bell (docs/design.md 8.3) at the\n"
              "pixel's proxy point, flat cap, ring touching a wall / centred; eps in [1, 2];\n"
              "placements off the image or proxy skipped with a warning.\n"
              "Size: radius (px; the equal-volume sphere at the attachment depth for hang, the\n"
              "ring radius for the bell) or, hang only, \"volume\" in mm^3 (JSON).\n"
              "PLACEMENTS: a .json file ([{\"x\":..,\"y\":..,\"radius\":..|\"volume\":..}, ...] "
              "or\n"
              "{\"droplets\": [...]}, optional \"epsilon\", \"m\", \"n\"), a .csv file\n"
              "(x,y,radius[,epsilon[,m,n]] per line, '#' comments, optional header), or inline\n"
              "\"x,y,r[,eps];x,y,r...\". x, y are continuous pixel coordinates (pixel (i,j) has\n"
              "its centre at i+0.5, j+0.5). plugins/heightfield/README.md has the details.\n"
              "Stack: [meshes] proxy --hanging FILE  (pushes a mesh list; an optional mesh list\n"
              "below the proxy is appended to).";
        d.positional = { "placements" };
        d.inputs = { { "meshes", PortKind::Mesh, "mesh list to append to", true },
            { "proxy", PortKind::Data, "PROXY image (N, P, A + camera metadata)" } };
        d.outputs = { { "meshes", PortKind::Mesh, "input meshes + one mesh per placement" } };
        d.params = hanging_params().declarations();
        return d;
    }();
    return d;
}

bool
HangingDropletGenOp::run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
    std::vector<Item>& outputs) const
{
    HangingSettings settings;
    if (!hanging_params().parse(params, settings, ctx))
        return false;
    HangingResult result = hanging_droplets(*inputs[1].image, settings, {}, ctx.nthreads);
    if (!forward_result(result, ctx))
        return false;
    ctx.report_progress(1.0);
    outputs = { append_meshes(inputs[0], std::move(result.meshes), "--hanging") };
    return true;
}

} // namespace dfx
