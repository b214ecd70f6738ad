// SPDX-License-Identifier: Apache-2.0
// Frame ranges, frame patterns and manifests (frames.h, dfxtool.h).
#include "frames.h"

#include <cctype>
#include <cstdio>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>
#include <OpenImageIO/strutil.h>

#include <dfx/budget.h>
#include <dfx/image_io.h>
#include <dfx/param_table.h>

#include "dfxtool.h"

namespace dfx::tool {

using OIIO::Strutil::fmt::format;

bool
parse_frame_range(const std::string& text, std::vector<int>& frames, std::string* error)
{
    frames.clear();
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        frames.clear();
        return false;
    };
    const std::string usage = " (use 1-10, 1-10x2 or 1,3,5)";
    // A frame number: a decimal integer within int (no "1.5", no wrap of 99999999999).
    auto number = [&](const std::string& t, long long& v) {
        return param_text::parse_integer(t, v) && v >= std::numeric_limits<int>::min()
            && v <= std::numeric_limits<int>::max();
    };
    // Count first, in 64 bits, so a huge range fails before anything is allocated.
    struct Piece {
        long long first, last, step;
    };
    std::vector<Piece> pieces;
    double count = 0;
    for (auto& piece_sv : OIIO::Strutil::splitsv(text, ",")) {
        std::string piece = OIIO::Strutil::strip(piece_sv);
        long long step = 1;
        const size_t x = piece.find('x');
        if (x != std::string::npos) {
            if (!param_text::parse_integer(piece.substr(x + 1), step) || step <= 0
                || step > std::numeric_limits<int>::max())
                return fail("bad frame step '" + piece.substr(x + 1) + "' in '" + text
                    + "' (a whole number from 1 to 2147483647)");
            piece = piece.substr(0, x);
        }
        // "N" or "N-M"; either may be negative ("-5--1").
        const size_t dash = piece.find('-', 1);
        long long first = 0, last = 0;
        if (dash == std::string::npos) {
            if (!number(piece, first))
                return fail("bad frame range '" + text + "': '" + piece
                    + "' is not a frame number within [-2147483648, 2147483647]" + usage);
            last = first;
        } else if (!number(piece.substr(0, dash), first) || !number(piece.substr(dash + 1), last)) {
            return fail("bad frame range '" + text + "': '" + piece
                + "' is not FIRST-LAST with whole numbers within [-2147483648, 2147483647]"
                + usage);
        }
        pieces.push_back({ first, last, step });
        count += double((first <= last ? last - first : first - last) / step + 1);
    }
    if (pieces.empty())
        return fail("empty frame range '" + text + "'");
    // Each frame runs the whole command: a count no one means to run is a typo.
    constexpr double max_frames = 1e6;
    if (count > max_frames)
        return fail(format("frame range '{}' has {:.0f} frames, more than the {:.0f} dfxtool runs "
                           "in one command",
            text, count, max_frames));
    std::string why;
    if (!check_memory(count * sizeof(int), "frame range '" + text + "'", &why))
        return fail(why);
    frames.reserve(size_t(count));
    for (const Piece& p : pieces) {
        // 64-bit counters: the last step cannot overflow past INT_MAX.
        if (p.first <= p.last)
            for (long long f = p.first; f <= p.last; f += p.step)
                frames.push_back(int(f));
        else
            for (long long f = p.first; f >= p.last; f -= p.step)
                frames.push_back(int(f));
    }
    return true;
}

std::string
substitute_frame(const std::string& text, int frame, bool* changed)
{
    std::string out;
    bool any = false;
    for (size_t i = 0; i < text.size();) {
        const char c = text[i];
        if (c == '#' || c == '@') {
            int width = 0;
            while (i < text.size() && (text[i] == '#' || text[i] == '@')) {
                width += text[i] == '#' ? 4 : 1;
                ++i;
            }
            out += format("{:0{}d}", frame, width);
            any = true;
        } else if (c == '{' && text.compare(i, 14, "{FRAME_NUMBER}") == 0) {
            out += std::to_string(frame);
            any = true;
            i += 14;
        } else if (c == '{' && text.compare(i, 18, "{FRAME_NUMBER_PAD}") == 0) {
            out += format("{:04d}", frame); // oiiotool's default padding, 4
            any = true;
            i += 18;
        } else if (c == '%' && i + 1 < text.size()) {
            size_t j = i + 1;
            while (j < text.size() && std::isdigit(static_cast<unsigned char>(text[j])))
                ++j;
            if (j < text.size() && text[j] == 'd') {
                const std::string spec = text.substr(i, j - i + 1);
                char buf[64];
                std::snprintf(buf, sizeof(buf), spec.c_str(), frame);
                out += buf;
                any = true;
                i = j + 1;
            } else {
                out += c;
                ++i;
            }
        } else {
            out += c;
            ++i;
        }
    }
    if (changed)
        *changed = any;
    return out;
}

namespace {

bool
is_identifier(const std::string& s)
{
    if (s.empty() || !(std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_'))
        return false;
    for (char c : s)
        if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_'))
            return false;
    return true;
}

// One CSV record from `text` at `pos` (RFC 4180: "..." quotes, "" inside them
// is a quote, records end at a newline outside quotes; a trailing \r is dropped).
bool
csv_record(const std::string& text, size_t& pos, std::vector<std::string>& fields, std::string* why)
{
    fields.assign(1, std::string());
    bool quoted = false;
    while (pos < text.size()) {
        const char c = text[pos++];
        if (quoted) {
            if (c == '"' && pos < text.size() && text[pos] == '"')
                fields.back() += '"', ++pos;
            else if (c == '"')
                quoted = false;
            else
                fields.back() += c;
        } else if (c == '"') {
            quoted = true;
        } else if (c == ',') {
            fields.emplace_back();
        } else if (c == '\n') {
            break;
        } else if (c != '\r') {
            fields.back() += c;
        }
    }
    if (quoted) {
        *why = "a quoted field is not closed";
        return false;
    }
    for (std::string& f : fields)
        f = OIIO::Strutil::strip(f);
    return true;
}

bool
read_csv(const std::string& text, Manifest& m, std::string* why)
{
    size_t pos = 0, line = 0;
    std::vector<std::string> fields;
    while (pos < text.size()) {
        ++line;
        if (!csv_record(text, pos, fields, why)) {
            *why = format("line {}: {}", line, *why);
            return false;
        }
        if (fields.size() == 1 && fields[0].empty())
            continue; // a blank line
        if (m.columns.empty()) {
            std::set<std::string> seen;
            for (const std::string& name : fields) {
                if (!is_identifier(name)) {
                    *why = format("line {} (the header): column name '{}' is not an identifier "
                                  "(letters, digits, _; it is used as {{{}}})",
                        line, name, name);
                    return false;
                }
                if (!seen.insert(name).second) {
                    *why = format("line {} (the header): column '{}' appears twice", line, name);
                    return false;
                }
            }
            m.columns = fields;
            continue;
        }
        if (fields.size() != m.columns.size()) {
            *why = format("line {}: {} fields, the header has {} columns", line, fields.size(),
                m.columns.size());
            return false;
        }
        std::map<std::string, std::string> row;
        for (size_t k = 0; k < fields.size(); ++k)
            row[m.columns[k]] = fields[k];
        m.rows.push_back(std::move(row));
    }
    return true;
}

bool
read_json(const std::string& text, Manifest& m, std::string* why)
{
    nlohmann::json doc;
    try {
        doc = nlohmann::json::parse(text);
    } catch (const std::exception& e) {
        *why = std::string("not valid JSON: ") + e.what();
        return false;
    }
    if (!doc.is_array()) {
        *why = "the JSON manifest must be an array of objects, one per run";
        return false;
    }
    std::set<std::string> columns;
    for (size_t r = 0; r < doc.size(); ++r) {
        if (!doc[r].is_object()) {
            *why = format("row {}: not an object", r + 1);
            return false;
        }
        std::map<std::string, std::string> row;
        for (auto it = doc[r].begin(); it != doc[r].end(); ++it) {
            if (!is_identifier(it.key())) {
                *why = format(
                    "row {}: key '{}' is not an identifier (letters, digits, _)", r + 1, it.key());
                return false;
            }
            const nlohmann::json& v = it.value();
            if (v.is_string())
                row[it.key()] = v.get<std::string>();
            else if (v.is_boolean())
                row[it.key()] = v.get<bool>() ? "1" : "0";
            else if (v.is_number())
                row[it.key()] = v.dump();
            else {
                *why = format("row {}: '{}' is not a string, number or boolean", r + 1, it.key());
                return false;
            }
            if (columns.insert(it.key()).second)
                m.columns.push_back(it.key());
        }
        m.rows.push_back(std::move(row));
    }
    for (size_t r = 0; r < m.rows.size(); ++r)
        for (const std::string& c : m.columns)
            if (!m.rows[r].count(c)) {
                *why = format("row {} has no '{}' (other rows have it)", r + 1, c);
                return false;
            }
    return true;
}

} // namespace

bool
read_manifest(const std::string& path, Manifest& manifest, std::string* why)
{
    manifest = Manifest();
    manifest.path = path;
    std::string reason;
    auto fail = [&](const std::string& message) {
        if (why)
            *why = "manifest '" + path + "': " + message;
        return false;
    };
    if (!check_input_file(path, &reason))
        return fail(reason);
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in && !in.eof())
        return fail("cannot be read");
    const bool json = OIIO::Strutil::iends_with(path, ".json");
    if (!(json ? read_json(text.str(), manifest, &reason)
               : read_csv(text.str(), manifest, &reason)))
        return fail(reason);
    if (manifest.rows.empty())
        return fail("has no rows");
    return true;
}

bool
select_manifest_rows(
    const Manifest& manifest, bool selected, std::vector<int>& frames, std::string* why)
{
    const int rows = int(manifest.rows.size());
    if (!selected) {
        frames.clear();
        for (int r = 1; r <= rows; ++r)
            frames.push_back(r);
        return true;
    }
    for (int f : frames)
        if (f < 1 || f > rows) {
            if (why)
                *why = format("row {} is not in manifest '{}', which has rows 1 to {}", f,
                    manifest.path, rows);
            return false;
        }
    return true;
}

bool
substitute_fields(const std::string& text, const Manifest& manifest, size_t row, std::string& out,
    std::string* why)
{
    out.clear();
    for (size_t i = 0; i < text.size();) {
        const size_t close = text[i] == '{' ? text.find('}', i) : std::string::npos;
        const std::string name
            = close == std::string::npos ? std::string() : text.substr(i + 1, close - i - 1);
        if (!is_identifier(name) || name == "FRAME_NUMBER" || name == "FRAME_NUMBER_PAD") {
            out += text[i++];
            continue;
        }
        const auto value = manifest.rows[row].find(name);
        if (value == manifest.rows[row].end()) {
            if (why)
                *why = format("'{}' names {{{}}}, but manifest '{}' has no column '{}' (columns: "
                              "{})",
                    text, name, manifest.path, name, OIIO::Strutil::join(manifest.columns, ", "));
            return false;
        }
        out += value->second;
        i = close + 1;
    }
    return true;
}

bool
expand_arguments(const std::vector<std::string>& args, int frame, const Manifest* manifest,
    std::vector<std::string>& out, std::string* why)
{
    out.clear();
    for (const std::string& a : args) {
        std::string filled = a;
        if (manifest && !substitute_fields(a, *manifest, size_t(frame - 1), filled, why))
            return false;
        out.push_back(substitute_frame(filled, frame));
    }
    return true;
}

} // namespace dfx::tool
