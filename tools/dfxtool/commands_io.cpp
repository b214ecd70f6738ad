// SPDX-License-Identifier: Apache-2.0
#include "commands_io.h"

#include <cstdlib>
#include <vector>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/strutil.h>

namespace dfx::tool {

using OIIO::Strutil::fmt::format;

namespace {

/// The whole of `text` is a number (std::strtof accepts it to the end).
bool
whole_float(const std::string& text, float& value)
{
    if (text.empty())
        return false;
    char* end = nullptr;
    value = std::strtof(text.c_str(), &end);
    return end && *end == '\0';
}

bool
whole_int(const std::string& text, int& value)
{
    if (text.empty())
        return false;
    char* end = nullptr;
    const long v = std::strtol(text.c_str(), &end, 10);
    if (!end || *end != '\0' || v < -2147483647L - 1 || v > 2147483647L)
        return false;
    value = int(v);
    return true;
}

int
find_channel(const OIIO::ImageSpec& spec, const std::string& name)
{
    // Exact first, then case-insensitive, as oiiotool.
    for (int c = 0; c < spec.nchannels; ++c)
        if (spec.channel_name(c) == name)
            return c;
    for (int c = 0; c < spec.nchannels; ++c)
        if (OIIO::Strutil::iequals(spec.channel_name(c), name))
            return c;
    return -1;
}

} // namespace

bool
shuffle_channels(
    const OIIO::ImageBuf& src, const std::string& chanlist, OIIO::ImageBuf& dst, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    std::string list = chanlist;
    if (list == "RGB") // oiiotool's synonyms
        list = "R,G,B";
    else if (list == "RGBA")
        list = "R,G,B,A";
    const OIIO::ImageSpec& spec = src.spec();
    const std::string known = OIIO::Strutil::join(spec.channelnames, ",");
    std::vector<int> order;
    std::vector<float> values;
    std::vector<std::string> names;
    const std::vector<std::string> pieces = OIIO::Strutil::splits(list, ",");
    if (list.empty() || pieces.empty())
        return fail("empty channel list (use e.g. R,G,B or A=1.0)");
    for (size_t k = 0; k < pieces.size(); ++k) {
        const std::string piece = OIIO::Strutil::strip(pieces[k]);
        std::string new_name, old_name;
        int channel = -1;
        float value = 0.0f;
        const size_t eq = piece.find('=');
        if (eq == std::string::npos) {
            int index = -1;
            if (whole_int(piece, index) && index >= 0 && index < spec.nchannels)
                channel = index; // <int>: the old channel by index
            else
                old_name = piece; // oldname
        } else {
            new_name = piece.substr(0, eq);
            const std::string rhs = piece.substr(eq + 1);
            if (rhs.empty())
                return fail("channel '" + piece + "' in '" + chanlist
                    + "' has nothing after '=' (use NEW=OLD or NEW=value)");
            if (!whole_float(rhs, value)) // newname=float, =float: a constant
                old_name = rhs; // newname=oldname
        }
        if (!old_name.empty()) {
            channel = find_channel(spec, old_name);
            if (channel < 0)
                return fail("no channel '" + old_name + "' in '" + chanlist + "' (the image has "
                    + known + ")");
        } else if (eq == std::string::npos && channel < 0) {
            return fail("empty or bad channel '" + piece + "' in '" + chanlist + "'");
        }
        if (new_name.empty() && channel >= 0)
            new_name = spec.channel_name(channel);
        if (new_name.empty()) {
            static const char* rgbaz[] = { "R", "G", "B", "A", "Z" };
            new_name = k <= 4 ? rgbaz[k] : format("channel{}", k);
        }
        order.push_back(channel);
        values.push_back(value);
        names.push_back(new_name);
    }
    if (!OIIO::ImageBufAlgo::channels(dst, src, int(order.size()), order.data(), values.data(),
            names.data(), /*shuffle_channel_names=*/false))
        return fail(dst.geterror());
    return true;
}

bool
set_attribute(OIIO::ImageSpec& spec, const std::string& name, const std::string& value,
    const std::string& type_name, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    if (name.empty())
        return fail("an attribute needs a name");
    if (value.empty() && type_name.empty()) { // oiiotool: an empty value erases it
        spec.erase_attribute(name);
        return true;
    }
    OIIO::TypeDesc type = type_name.empty() ? OIIO::TypeUnknown : OIIO::TypeDesc(type_name);
    if (!type_name.empty() && type == OIIO::TypeUnknown)
        return fail("unknown attribute type '" + type_name
            + "' (int, float, double, string, or arrays such as float[8])");
    if (type == OIIO::TypeUnknown) {
        // Inferred as oiiotool: an integer, else a number, else a string.
        int i = 0;
        float f = 0;
        if (whole_int(value, i))
            spec.attribute(name, i);
        else if (whole_float(value, f))
            spec.attribute(name, f);
        else
            spec.attribute(name, value);
        return true;
    }
    if (type == OIIO::TypeString) {
        spec.attribute(name, value);
        return true;
    }
    // Numbers: one per element of the type, comma separated.
    const std::vector<std::string> pieces = OIIO::Strutil::splits(value, ",");
    const size_t count = size_t(type.numelements()) * size_t(type.aggregate);
    if (pieces.size() != count)
        return fail(format("attribute '{}' of type {} needs {} comma-separated value{}, got {}",
            name, type_name, count, count == 1 ? "" : "s", pieces.size()));
    std::vector<int> ints;
    std::vector<float> floats;
    std::vector<double> doubles;
    for (const std::string& p : pieces) {
        float f = 0;
        int i = 0;
        const std::string t = OIIO::Strutil::strip(p);
        if (type.basetype == OIIO::TypeDesc::INT && whole_int(t, i))
            ints.push_back(i);
        else if (type.basetype == OIIO::TypeDesc::FLOAT && whole_float(t, f))
            floats.push_back(f);
        else if (type.basetype == OIIO::TypeDesc::DOUBLE && whole_float(t, f))
            doubles.push_back(std::strtod(t.c_str(), nullptr));
        else
            return fail(
                "'" + t + "' is not a value of type " + type_name + " (attribute '" + name + "')");
    }
    if (!ints.empty())
        spec.attribute(name, type, ints.data());
    else if (!floats.empty())
        spec.attribute(name, type, floats.data());
    else if (!doubles.empty())
        spec.attribute(name, type, doubles.data());
    else
        return fail(
            "attribute type " + type_name + " is not supported (int, float, double, string)");
    return true;
}

bool
is_colour_tag(const std::string& name)
{
    for (const char* tag :
        { "colorInteropID", "dfx:ColorSpace", "oiio:ColorSpace", "chromaticities" })
        if (OIIO::Strutil::iequals(name, tag))
            return true;
    return false;
}

std::string
describe_info(const Item& item, const std::string& name, bool verbose)
{
    if (item.is_mesh())
        return format("{:<20} : mesh list\n", name);
    const OIIO::ImageBuf& buf = *item.image;
    const OIIO::ImageSpec& spec = buf.spec();
    const OIIO::ImageSpec& native = buf.nativespec();
    // The pixel type as the file stores it: "float", or per channel "half/float".
    std::string type = native.format.c_str();
    if (!native.channelformats.empty()) {
        std::vector<std::string> types;
        for (const OIIO::TypeDesc& t : native.channelformats)
            types.emplace_back(t.c_str());
        type = OIIO::Strutil::join(types, "/");
    }
    std::string out = format("{:<20} : {:4} x {:4}, {} channel, {} {}\n", name, spec.width,
        spec.height, spec.nchannels, type, buf.file_format_name());
    if (!verbose)
        return out;
    out += "    channel list: " + OIIO::Strutil::join(spec.channelnames, ", ") + "\n";
    if (native.tile_width > 0)
        out += format("    tile size: {} x {}\n", native.tile_width, native.tile_height);
    if (spec.x != 0 || spec.y != 0)
        out += format("    pixel data origin: x={}, y={}\n", spec.x, spec.y);
    if (spec.full_width != spec.width || spec.full_height != spec.height || spec.full_x != spec.x
        || spec.full_y != spec.y) {
        out += format("    full/display size: {} x {}\n", spec.full_width, spec.full_height);
        out += format("    full/display origin: {}, {}\n", spec.full_x, spec.full_y);
    }
    for (const OIIO::ParamValue& p : spec.extra_attribs) {
        const std::string value
            = p.type() == OIIO::TypeString ? "\"" + p.get_string() + "\"" : p.get_string(1 << 16);
        out += "    " + p.name().string() + ": " + value + "\n";
    }
    if (!item.is_data && !item.colorspace.empty())
        out += "    dfx colour space: " + item.colorspace + "\n";
    return out;
}

} // namespace dfx::tool
