// SPDX-License-Identifier: Apache-2.0
#include <dfx/operator.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

#include <OpenImageIO/strutil.h>

#include <dfx/mesh.h>
#include <dfx/param_table.h>
#include <dfx/result.h>
#include <dfx/sampling.h>

namespace dfx {

unsigned
OpContext::seed_for_frame(unsigned seed, bool fixed) const
{
    if (fixed || !frame)
        return seed;
    // A splitmix64 hash of (seed, frame): neighbouring frames get unrelated
    // streams; the range matches the seed= modifiers' [0, 2^31).
    const uint64_t key = (uint64_t(seed) << 32) ^ uint64_t(uint32_t(*frame));
    return unsigned(mix64(key ^ 0x6672616d65ULL) & 0x7fffffffULL);
}

const ParamDesc*
OpDecl::find_param(const std::string& param_name) const
{
    for (const ParamDesc& p : params)
        if (p.name == param_name)
            return &p;
    return nullptr;
}

int
OpDecl::required_input_count() const
{
    int n = 0;
    for (const PortDesc& p : inputs)
        n += p.optional ? 0 : 1;
    return n;
}

Item
Item::colour(OIIO::ImageBuf buf, std::string colorspace, std::string source)
{
    Item item;
    item.image = std::make_shared<OIIO::ImageBuf>(std::move(buf));
    item.colorspace = std::move(colorspace);
    item.source = std::move(source);
    return item;
}

Item
Item::data(OIIO::ImageBuf buf, std::string source)
{
    Item item;
    item.image = std::make_shared<OIIO::ImageBuf>(std::move(buf));
    item.is_data = true;
    item.source = std::move(source);
    return item;
}

Item
Item::mesh(MeshList meshes, std::string source)
{
    Item item;
    item.meshes = std::make_shared<const MeshList>(std::move(meshes));
    item.source = std::move(source);
    return item;
}

Item
append_meshes(const Item& below, MeshList created, std::string source)
{
    const bool have_input = below.meshes != nullptr;
    if (created.empty() && have_input)
        return below;
    MeshList all = have_input ? *below.meshes : MeshList();
    for (TriangleMesh& m : created)
        all.push_back(std::move(m));
    return Item::mesh(std::move(all), std::move(source));
}

namespace {

using param_text::parse_bool;
using param_text::split_list;
bool
parse_double(const std::string& text, double& value)
{
    return param_text::parse_number(text, value);
}

std::string
range_text(const ParamDesc& p)
{
    std::ostringstream out;
    out << "[" << p.min_value << ", " << p.max_value << "]";
    return out.str();
}

} // namespace

bool
check_param_value(const ParamDesc& p, const std::string& text, std::string* why)
{
    auto fail = [&](const std::string& reason) {
        if (why)
            *why = reason;
        return false;
    };
    double v = 0;
    switch (p.type) {
    case ParamType::Int: {
        long long i = 0;
        if (!param_text::parse_integer(text, i))
            return fail("'" + p.name + "' must be an integer, got '" + text + "'");
        if (double(i) < p.min_value || double(i) > p.max_value)
            return fail("'" + p.name + "' = " + text + " is outside " + range_text(p));
        return true;
    }
    case ParamType::Float:
        if (!parse_double(text, v))
            return fail("'" + p.name + "' must be a finite number, got '" + text + "'");
        if (v < p.min_value || v > p.max_value)
            return fail("'" + p.name + "' = " + text + " is outside " + range_text(p));
        return true;
    case ParamType::Bool: {
        bool b;
        if (!parse_bool(text, b))
            return fail("'" + p.name + "' must be 0 or 1, got '" + text + "'");
        return true;
    }
    case ParamType::FloatList: {
        const auto parts = split_list(text);
        if (p.list_size > 0 && int(parts.size()) != p.list_size)
            return fail("'" + p.name + "' needs " + std::to_string(p.list_size)
                + " comma-separated numbers, got '" + text + "'");
        for (const auto& part : parts) {
            if (!parse_double(part, v))
                return fail(
                    "'" + p.name + "' must be numbers separated by commas, got '" + text + "'");
            if (v < p.min_value || v > p.max_value)
                return fail("'" + p.name + "' value " + part + " is outside " + range_text(p));
        }
        return true;
    }
    case ParamType::Enum:
        for (const auto& c : p.choices)
            if (c == text)
                return true;
        return fail("'" + p.name + "' must be one of " + OIIO::Strutil::join(p.choices, ", ")
            + ", got '" + text + "'");
    case ParamType::String:
        return true;
    }
    return true;
}

bool
Params::set(const std::string& name, const std::string& value, std::string* why)
{
    const ParamDesc* p = m_decl ? m_decl->find_param(name) : nullptr;
    if (!p) {
        if (why)
            *why = "unknown modifier '" + name + "'";
        return false;
    }
    if (!check_param_value(*p, value, why))
        return false;
    m_values[name] = value;
    return true;
}

std::string
Params::raw(const std::string& name) const
{
    auto it = m_values.find(name);
    if (it != m_values.end())
        return it->second;
    const ParamDesc* p = m_decl ? m_decl->find_param(name) : nullptr;
    if (!p) {
        if (std::find(m_undeclared.begin(), m_undeclared.end(), name) == m_undeclared.end())
            m_undeclared.push_back(name);
        return std::string();
    }
    return p->default_value;
}

int
Params::get_int(const std::string& name) const
{
    // Values were checked by set() against the declared range; a range wider
    // than int's is clamped rather than wrapped.
    long long v = 0;
    if (!param_text::parse_integer(raw(name), v))
        return 0;
    return int(
        std::clamp<long long>(v, std::numeric_limits<int>::min(), std::numeric_limits<int>::max()));
}

float
Params::get_float(const std::string& name) const
{
    double v = 0;
    return parse_double(raw(name), v) ? float(v) : 0.0f;
}

bool
Params::get_bool(const std::string& name) const
{
    bool b = false;
    return parse_bool(raw(name), b) && b;
}

std::string
Params::get_string(const std::string& name) const
{
    return raw(name);
}

std::vector<float>
Params::get_floats(const std::string& name) const
{
    std::vector<float> values;
    const std::string text = raw(name);
    if (OIIO::Strutil::strip(text).empty())
        return values;
    for (const auto& part : split_list(text)) {
        double v = 0;
        values.push_back(parse_double(part, v) ? float(v) : 0.0f);
    }
    return values;
}

// ---------------------------------------------------------------------------
// Parameter text (shared by Params and ParamTable)
// ---------------------------------------------------------------------------

namespace param_text {

bool
parse_number(const std::string& text, double& value)
{
    const std::string t = OIIO::Strutil::strip(text);
    if (t.empty())
        return false;
    char* end = nullptr;
    errno = 0;
    value = std::strtod(t.c_str(), &end);
    return errno == 0 && end && *end == '\0' && std::isfinite(value);
}

bool
parse_integer(const std::string& text, long long& value)
{
    const std::string t = OIIO::Strutil::strip(text);
    const size_t first_digit = t.size() && (t[0] == '-' || t[0] == '+') ? 1 : 0;
    if (first_digit == t.size())
        return false;
    for (size_t k = first_digit; k < t.size(); ++k)
        if (!std::isdigit(static_cast<unsigned char>(t[k])))
            return false;
    char* end = nullptr;
    errno = 0;
    value = std::strtoll(t.c_str(), &end, 10);
    return errno == 0 && end && *end == '\0';
}

bool
parse_bool(const std::string& text, bool& value)
{
    const std::string t = OIIO::Strutil::lower(OIIO::Strutil::strip(text));
    if (t == "1" || t == "true" || t == "on" || t == "yes") {
        value = true;
        return true;
    }
    if (t == "0" || t == "false" || t == "off" || t == "no") {
        value = false;
        return true;
    }
    return false;
}

std::vector<std::string>
split_list(const std::string& text)
{
    std::vector<std::string> parts;
    for (auto& piece : OIIO::Strutil::splitsv(text, ","))
        parts.emplace_back(OIIO::Strutil::strip(piece));
    return parts;
}

namespace {
// fmt's shortest round-trip text, with the exponent written as C++ source
// would be ("1e-6", not "1e-06").
std::string
tidy_exponent(std::string text)
{
    const size_t e = text.find('e');
    if (e == std::string::npos)
        return text;
    std::string mantissa = text.substr(0, e), exponent = text.substr(e + 1);
    std::string sign;
    if (!exponent.empty() && (exponent[0] == '-' || exponent[0] == '+')) {
        if (exponent[0] == '-')
            sign = "-";
        exponent.erase(0, 1);
    }
    while (exponent.size() > 1 && exponent[0] == '0')
        exponent.erase(0, 1);
    return mantissa + "e" + sign + exponent;
}
} // namespace

std::string
format_float(float value)
{
    return tidy_exponent(OIIO::Strutil::fmt::format("{}", value));
}

std::string
format_double(double value)
{
    return tidy_exponent(OIIO::Strutil::fmt::format("{}", value));
}

} // namespace param_text

// ---------------------------------------------------------------------------
// Results
// ---------------------------------------------------------------------------

bool
forward_result(const Result& result, OpContext& ctx, const std::string& context)
{
    for (const std::string& w : result.warnings())
        ctx.warn(w);
    for (const std::string& i : result.infos())
        ctx.info(i);
    if (!result.has_error())
        return true;
    return ctx.fail(context + result.geterror(false));
}

} // namespace dfx
