// SPDX-License-Identifier: Apache-2.0
#include "hanging_droplets.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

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
        if (!number("x", p.x, true) || !number("y", p.y, true)
            || !number(radius_key, p.radius, true) || !number("epsilon", p.epsilon, false)
            || !integer("m", p.slices) || !integer("n", p.levels))
            return false;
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
                  { { "surface", HangingAttach::Surface }, { "centre", HangingAttach::Centre } },
                  "surface: ring touches a wall (centre shifted by r*n_horizontal); centre: ring "
                  "centred on the proxy point");
    return table;
}

bool
make_hanging_droplets(HangingResult& out, const std::vector<HangingPlacement>& placements,
    const ProxySurface& proxy, const HangingSettings& settings)
{
    HangingReport& report = out.report;
    report = HangingReport();
    std::string why;
    if (!check_memory(hanging_meshes_bytes(placements),
            format("{} hanging droplets", placements.size()), &why)) {
        out.error(why);
        return false;
    }
    const Camera& cam = proxy.camera();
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
        d.help = "Hanging droplets (paper 5.1) at listed pixels of the proxy";
        d.description
            = "Paper §5.1 / docs/design.md §8.3: m slices, n levels, m*n + 1 vertices; level i at "
              "polar\n"
              "angle a_i = (pi/2)(n-i+1)/n from the apex keeps its depth r*cos(a_i) and gets the\n"
              "radius r_i = w_i*|(r/pi)*asin(2cos(a_i) - 1) - r/2|, w_i = 1 + (eps-1)*cos(a_i),\n"
              "eps in [1, 2] (smaller eps, longer droplet; outside is an error). Raised-cosine\n"
              "bell: radius r at the attachment ring, 0 at the apex. The ring is perpendicular to\n"
              "gravity (world -Y), attached at the proxy point under the pixel and closed by a\n"
              "flat cap (crease); r = radius_px * pixel footprint at that depth.\n"
              "PLACEMENTS: a .json file ([{\"x\":..,\"y\":..,\"radius\":..,\"epsilon\":..}, ...] "
              "or\n"
              "{\"droplets\": [...]}, optional \"m\", \"n\"), a .csv file "
              "(x,y,radius[,epsilon[,m,n]]\n"
              "per line, '#' comments, optional header), or inline \"x,y,r[,eps];x,y,r...\".\n"
              "x, y are continuous pixel coordinates (pixel (i,j) has its centre at i+0.5, "
              "j+0.5).\n"
              "Placements outside the image or the proxy are skipped with a warning.\n"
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
