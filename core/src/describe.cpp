// SPDX-License-Identifier: Apache-2.0
#include <dfx/describe.h>

#include <cmath>

#include <OpenImageIO/strutil.h>

using OIIO::Strutil::fmt::format;

namespace dfx {

std::string
port_kind_name(PortKind kind)
{
    switch (kind) {
    case PortKind::Colour:
        return "colour";
    case PortKind::Data:
        return "data";
    case PortKind::Mesh:
        return "mesh";
    }
    return "?";
}

std::string
param_type_name(const ParamDesc& p)
{
    switch (p.type) {
    case ParamType::Int:
        return "int";
    case ParamType::Float:
        return "float";
    case ParamType::Bool:
        return "bool";
    case ParamType::String:
        return "string";
    case ParamType::FloatList:
        return p.list_size > 0 ? "float[" + std::to_string(p.list_size) + "]" : "float list";
    case ParamType::Enum:
        return OIIO::Strutil::join(p.choices, "|");
    }
    return "?";
}

std::string
param_range_text(const ParamDesc& p)
{
    if (p.type != ParamType::Int && p.type != ParamType::Float && p.type != ParamType::FloatList)
        return "";
    const bool lo = std::isfinite(p.min_value), hi = std::isfinite(p.max_value);
    if (!lo && !hi)
        return "";
    return format(" range [{}, {}]", lo ? format("{}", p.min_value) : "-inf",
        hi ? format("{}", p.max_value) : "inf");
}

} // namespace dfx
