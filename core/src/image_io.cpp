// SPDX-License-Identifier: Apache-2.0
#include <dfx/image_io.h>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imagecache.h>
#include <OpenImageIO/strutil.h>

#include <dfx/budget.h>
#include <dfx/color.h>
#include <dfx/mesh.h>
#include <dfx/metadata.h>
#include <dfx/output_commit.h>

namespace fs = std::filesystem;
using OIIO::ImageBuf;
using OIIO::TypeDesc;

namespace dfx {

namespace {

std::string
extension_of(const std::string& path)
{
    return OIIO::Strutil::lower(fs::path(path).extension().string());
}

bool
is_exr(const std::string& path)
{
    return extension_of(path) == ".exr";
}

bool
is_tiff(const std::string& path)
{
    const std::string ext = extension_of(path);
    return ext == ".tif" || ext == ".tiff";
}

} // namespace

bool
parse_datatype(const std::string& text, TypeDesc& type, int& bits, std::string* error)
{
    // oiiotool's -d names; uint10 and uint12 are uint16 with fewer bits.
    static const std::pair<const char*, TypeDesc> names[] = {
        { "uint8", OIIO::TypeUInt8 },
        { "sint8", OIIO::TypeInt8 },
        { "uint10", OIIO::TypeUInt16 },
        { "uint12", OIIO::TypeUInt16 },
        { "uint16", OIIO::TypeUInt16 },
        { "sint16", OIIO::TypeInt16 },
        { "uint32", OIIO::TypeUInt32 },
        { "sint32", OIIO::TypeInt32 },
        { "half", OIIO::TypeHalf },
        { "float", OIIO::TypeFloat },
        { "double", OIIO::TypeDesc::DOUBLE },
    };
    for (const auto& [name, t] : names)
        if (OIIO::Strutil::iequals(text, name)) {
            type = t;
            bits = OIIO::Strutil::iequals(text, "uint10") ? 10
                : OIIO::Strutil::iequals(text, "uint12")  ? 12
                                                          : 0;
            return true;
        }
    if (error)
        *error = "unknown data type '" + text
            + "' (use uint8, sint8, uint10, uint12, uint16, sint16, uint32, sint32, half, float or "
              "double)";
    return false;
}

std::string
colorspace_from_metadata(const OIIO::ImageSpec& spec, TypeDesc format)
{
    for (const char* attr : { "colorInteropID", "dfx:ColorSpace", "oiio:ColorSpace" }) {
        std::string value = spec.get_string_attribute(attr);
        if (!value.empty())
            return value;
    }
    return format.is_floating_point() ? "scene_linear" : "sRGB";
}

namespace {

bool
get_chromaticities(const OIIO::ImageSpec& spec, Chromaticities& c)
{
    std::vector<float> values;
    if (!get_float_array(spec, "chromaticities", values, 8))
        return false;
    std::copy(values.begin(), values.end(), c.xy);
    return true;
}

} // namespace

std::string
identify_colorspace(const OIIO::ImageSpec& spec, TypeDesc format, const std::string& file_format,
    const ColorContext& color, std::vector<std::string>* warnings, const std::string& what)
{
    auto warn = [&](const std::string& why) {
        if (warnings)
            warnings->push_back(what + ": " + why);
    };
    // 1. colorInteropID: its name in the config, else (a config without the
    //    id as an alias) the config's linear space with the id's primaries.
    const std::string interop = spec.get_string_attribute("colorInteropID");
    if (!interop.empty()) {
        if (!color.resolve(interop).empty())
            return color.resolve(interop);
        const std::string by_primaries = color.interop_to_config(interop);
        if (!by_primaries.empty())
            return by_primaries;
        warn("colorInteropID '" + interop + "' names no colour space of the config");
    }
    // 2. Our own tag.
    const std::string own = spec.get_string_attribute("dfx:ColorSpace");
    if (!own.empty() && !color.resolve(own).empty())
        return color.resolve(own);
    // 3. EXR chromaticities (linear data) name the primaries.
    Chromaticities c;
    if (format.is_floating_point() && get_chromaticities(spec, c)) {
        double distance = 0;
        const std::string match = color.identify(c, &distance);
        if (!match.empty())
            return match;
        warn(OIIO::Strutil::fmt::format(
            "its chromaticities ({}) match no linear colour space of the config ({}); read as "
            "scene_linear '{}', the chromaticities are kept on pass-through",
            OIIO::Strutil::join(std::vector<float>(c.xy, c.xy + 8), ","),
            std::isfinite(distance)
                ? OIIO::Strutil::fmt::format("the closest differs by {:.3g} > {} in the adapted "
                                             "RGB to XYZ matrix",
                    distance, ColorContext::k_chromaticity_tolerance)
                : std::string("none of its spaces has known primaries"),
            color.scene_linear()));
        return color.scene_linear();
    }
    // 4. oiio:ColorSpace, except OpenEXR's: OIIO 2.4's EXR reader always
    //    says "Linear" (the writer drops it), so it tells nothing.
    const std::string oiio_space = spec.get_string_attribute("oiio:ColorSpace");
    if (!oiio_space.empty() && file_format != "openexr")
        return color.resolve(oiio_space).empty() ? oiio_space : color.resolve(oiio_space);
    if (!own.empty())
        return own; // unresolvable: the caller names it in its error
    // 5. By pixel type: float data is scene-linear, integer data sRGB.
    return color.resolve(format.is_floating_point() ? "scene_linear" : "sRGB");
}

void
tag_colorspace(OIIO::ImageSpec& spec, const Item& item, const ColorContext& color)
{
    if (!item.is_data && !color.is_data(item.colorspace)) {
        spec.attribute("oiio:ColorSpace", item.colorspace);
        spec.attribute("dfx:ColorSpace", item.colorspace);
        // An interop id only when the space has one (docs/design.md §16).
        const std::string interop = color.interop_id(item.colorspace);
        if (interop.empty())
            spec.erase_attribute("colorInteropID");
        else
            spec.attribute("colorInteropID", interop);
        // Chromaticities: the file's own when they still describe the pixels
        // (the same space, or primaries the config does not know, passed
        // through: any conversion erases them), else the space's.
        Chromaticities existing, own;
        const bool has_existing = get_chromaticities(spec, existing);
        const std::string existing_space = has_existing ? color.identify(existing) : "";
        if (has_existing && (existing_space.empty() || existing_space == item.colorspace))
            return;
        if (color.chromaticities(item.colorspace, own))
            spec.attribute("chromaticities", TypeDesc(TypeDesc::FLOAT, 8), own.xy);
        else
            spec.erase_attribute("chromaticities");
    } else {
        spec.erase_attribute("chromaticities");
        spec.attribute("colorInteropID", "data");
        spec.attribute("dfx:ColorSpace", "data");
        spec.attribute("oiio:ColorSpace", "raw");
    }
}

bool
is_mesh_file(const std::string& path)
{
    const std::string ext = extension_of(path);
    return ext == ".obj" || ext == ".ply";
}

bool
same_data_and_display_windows(const OIIO::ImageSpec& a, const OIIO::ImageSpec& b)
{
    return a.x == b.x && a.y == b.y && a.width == b.width && a.height == b.height
        && a.full_x == b.full_x && a.full_y == b.full_y && a.full_width == b.full_width
        && a.full_height == b.full_height;
}

std::string
windows_text(const OIIO::ImageSpec& s)
{
    return OIIO::Strutil::fmt::format("{}x{}{:+d}{:+d} (display {}x{}{:+d}{:+d})", s.width,
        s.height, s.x, s.y, s.full_width, s.full_height, s.full_x, s.full_y);
}

bool
is_display_format(const std::string& path)
{
    const std::string ext = extension_of(path);
    return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".gif" || ext == ".bmp"
        || ext == ".webp";
}

bool
check_input_file(const std::string& path, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = "cannot read '" + path + "': " + why;
        return false;
    };
    struct stat st { };
    if (::stat(path.c_str(), &st) != 0)
        return fail(errno == ENOENT ? std::string("file does not exist") : std::strerror(errno));
    if (S_ISDIR(st.st_mode))
        return fail("it is a folder");
    // A FIFO, a socket or a device would block or never end: only regular files.
    if (!S_ISREG(st.st_mode))
        return fail(std::string("not a regular file (")
            + (S_ISFIFO(st.st_mode)        ? "a FIFO"
                    : S_ISSOCK(st.st_mode) ? "a socket"
                    : S_ISCHR(st.st_mode)  ? "a character device"
                    : S_ISBLK(st.st_mode)  ? "a block device"
                                           : "a special file")
            + ")");
    if (::access(path.c_str(), R_OK) != 0)
        return fail(std::strerror(errno));
    return true;
}

/// The whole file when it starts with a JPEG's start-of-image marker (FF D8),
/// else empty: read once for both JPEG checks below.
static std::string
read_if_jpeg(const std::string& path)
{
    std::ifstream f(path, std::ios::binary);
    char soi[2] = {};
    if (!f.read(soi, 2) || static_cast<unsigned char>(soi[0]) != 0xFF
        || static_cast<unsigned char>(soi[1]) != 0xD8)
        return {};
    return std::string(soi, 2)
        + std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

/// libjpeg reports a file cut short only as a warning ("Premature end of JPEG
/// file", then grey rows) that OIIO 2.4 drops: a complete JPEG has an EOI
/// marker (FF D9) after its last start of scan (FF DA). Inside entropy-coded
/// data FF is always followed by 00 or a restart marker, so the search is exact.
/// `data` is the file's bytes.
static bool
jpeg_is_complete(const std::string& data)
{
    size_t last_sos = std::string::npos;
    for (size_t k = 0; k + 1 < data.size(); ++k)
        if (static_cast<unsigned char>(data[k]) == 0xFF
            && static_cast<unsigned char>(data[k + 1]) == 0xDA)
            last_sos = k;
    if (last_sos == std::string::npos)
        return false;
    for (size_t k = last_sos + 2; k + 1 < data.size(); ++k)
        if (static_cast<unsigned char>(data[k]) == 0xFF
            && static_cast<unsigned char>(data[k + 1]) == 0xD9)
            return true;
    return false;
}

/// A JPEG's marker segments before its first scan, walked as libjpeg reads
/// them: each must fit in the file, and an APP13 segment that OIIO 2.4 takes
/// for Photoshop IPTC data must hold what OIIO reads from it. OIIO checks
/// neither the segment's length against "Photoshop 3.0\0", "8BIM" and the
/// resource header it reads at fixed offsets nor the IPTC block's declared
/// size against the segment, and reads past the end of libjpeg's copy of the
/// segment (found by fuzz_image_input, under AddressSanitizer). `data` is the
/// file's bytes. Empty when the file is not a JPEG or its segments are sound;
/// else the reason.
static std::string
jpeg_segment_problem(const std::string& data)
{
    auto byte = [&](size_t k) { return static_cast<unsigned char>(data[k]); };
    if (data.size() < 2 || byte(0) != 0xFF || byte(1) != 0xD8)
        return {};
    size_t at = 2;
    while (at + 1 < data.size()) {
        // libjpeg skips what lies between segments (with a warning) up to the
        // next FF that a marker code follows; FF fill bytes before a code.
        if (byte(at) != 0xFF) {
            ++at;
            continue;
        }
        size_t m = at + 1;
        while (m < data.size() && byte(m) == 0xFF)
            ++m;
        if (m >= data.size())
            return {};
        const unsigned char marker = byte(m);
        if (marker == 0x00) { // a stuffed FF 00 is not a marker
            at = m + 1;
            continue;
        }
        if (marker == 0xDA || marker == 0xD9) // start of scan, end of image
            return {};
        if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) {
            at = m + 1;
            continue;
        }
        if (m + 2 >= data.size())
            return "the JPEG ends inside the marker FF"
                + OIIO::Strutil::fmt::format("{:02X}", marker) + " at byte " + std::to_string(at)
                + " (truncated)";
        const size_t length = (size_t(byte(m + 1)) << 8) | byte(m + 2);
        const size_t left = data.size() - (m + 1);
        const std::string name = OIIO::Strutil::fmt::format("FF{:02X}", marker);
        if (length < 2 || length > left)
            return "the JPEG segment " + name + " at byte " + std::to_string(at) + " declares "
                + std::to_string(length) + " bytes but the file has " + std::to_string(left)
                + " left (truncated or corrupt)";
        if (marker == 0xED) { // APP13
            const std::string segment = data.substr(m + 3, length - 2);
            static const std::string photoshop("Photoshop 3.0\0", 14), bim("8BIM");
            const std::string where = "the JPEG's APP13 segment at byte " + std::to_string(at);
            // OIIO compares with strcmp: a segment that matches as far as it goes
            // without a NUL is read past its end.
            const size_t head = std::min(segment.size(), photoshop.size());
            if (segment.compare(0, head, photoshop, 0, head) == 0) {
                if (segment.size() < photoshop.size())
                    return where + " ends inside its 'Photoshop 3.0' tag (corrupt)";
                const std::string rest = segment.substr(photoshop.size());
                const size_t tag = std::min(rest.size(), bim.size());
                if (rest.compare(0, tag, bim, 0, tag) == 0) {
                    // "8BIM", resource type (2), padding (4), IPTC size (2)
                    if (rest.size() < 6)
                        return where + " ends inside its 8BIM resource header (corrupt)";
                    const unsigned type = (unsigned(static_cast<unsigned char>(rest[4])) << 8)
                        | static_cast<unsigned char>(rest[5]);
                    if (type == 1028) {
                        if (rest.size() < 12)
                            return where + " ends inside its IPTC resource header (corrupt)";
                        const size_t iptc = (size_t(static_cast<unsigned char>(rest[10])) << 8)
                            | static_cast<unsigned char>(rest[11]);
                        if (iptc > rest.size() - 12)
                            return where + " declares " + std::to_string(iptc)
                                + " bytes of IPTC metadata but holds "
                                + std::to_string(rest.size() - 12) + " (corrupt)";
                    }
                }
            }
        }
        at = m + 1 + length;
    }
    return {};
}

/// A PNG's chunks must each fit in the file: libpng allocates (and zeroes) a
/// chunk's declared length before it finds the data missing, so a 357-byte
/// file declaring a 2 GiB text chunk costs seconds and gigabytes inside the
/// header read, before any check of ours (found by fuzz_image_input). Empty
/// when the file is not a PNG or its chunks fit; else the reason.
static std::string
png_chunk_problem(const std::string& path)
{
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    const std::streamoff size = f.tellg();
    f.seekg(0);
    unsigned char signature[8] = {};
    static const unsigned char png_signature[8] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n' };
    if (!f.read(reinterpret_cast<char*>(signature), 8)
        || !std::equal(signature, signature + 8, png_signature))
        return {};
    std::streamoff at = 8;
    while (at + 8 <= size) {
        unsigned char header[8];
        f.seekg(at);
        if (!f.read(reinterpret_cast<char*>(header), 8))
            break;
        const std::uint64_t length = (std::uint64_t(header[0]) << 24)
            | (std::uint64_t(header[1]) << 16) | (std::uint64_t(header[2]) << 8)
            | std::uint64_t(header[3]);
        const std::string type(reinterpret_cast<const char*>(header + 4), 4);
        if (at == 8 && type != "IHDR")
            return "the PNG's first chunk is '" + type + "', not IHDR (corrupt)";
        const std::uint64_t left = std::uint64_t(size - at - 8);
        // Data plus its 4-byte CRC; the PNG limit on a length is 2^31 - 1.
        if (length > 0x7fffffffu || length + 4 > left)
            return "the PNG chunk '" + type + "' at byte " + std::to_string(at) + " declares "
                + std::to_string(length) + " bytes but the file has " + std::to_string(left)
                + " left (truncated or corrupt)";
        if (type == "IEND")
            return {};
        at += std::streamoff(12 + length);
    }
    // A file that ends before a whole IHDR, or inside a chunk's 8-byte header:
    // refused here, not in libpng's reads (OIIO 2.4 loses an error string
    // when libpng's read callback hits the end and jumps out of it).
    if (at == 8)
        return "the PNG ends after its signature (truncated)";
    if (at < size)
        return "the PNG ends inside a chunk header at byte " + std::to_string(at) + " (truncated)";
    // Whole chunks but no IEND: cut at a chunk boundary (libpng would read
    // past the end, the same lost string).
    return "the PNG has no IEND chunk after byte " + std::to_string(at) + " (truncated)";
}

/// A little-endian uint32 (OpenEXR's byte order) from 4 bytes.
static std::uint32_t
le_uint32(const unsigned char* b)
{
    return std::uint32_t(b[0]) | std::uint32_t(b[1]) << 8 | std::uint32_t(b[2]) << 16
        | std::uint32_t(b[3]) << 24;
}

/// The bytes OpenEXR 3.1's reader of an attribute of `type` takes from the
/// stream at `f`, whose declared size is `declared`: fixed for most known
/// types, parsed for a channel list, a string vector and a preview; the
/// declared size for a string, a float vector's whole floats and the types
/// OpenEXR does not know (read whole). −1 when
/// the value runs past `declared` before its reader would stop.
static std::int64_t
exr_value_size(std::ifstream& f, const std::string& type, std::int64_t declared)
{
    static const std::map<std::string, std::int64_t> fixed = { { "box2i", 16 }, { "box2f", 16 },
        { "chromaticities", 32 }, { "compression", 1 }, { "deepImageState", 1 }, { "double", 8 },
        { "envmap", 1 }, { "float", 4 }, { "int", 4 }, { "keycode", 28 }, { "lineOrder", 1 },
        { "m33f", 36 }, { "m33d", 72 }, { "m44f", 64 }, { "m44d", 128 }, { "rational", 8 },
        { "tiledesc", 9 }, { "timecode", 8 }, { "v2i", 8 }, { "v2f", 8 }, { "v2d", 16 },
        { "v3i", 12 }, { "v3f", 12 }, { "v3d", 24 } };
    if (const auto it = fixed.find(type); it != fixed.end())
        return it->second;
    if (type == "floatvector")
        return declared / 4 * 4;
    if (type == "stringvector") {
        // Strings as int32 length and bytes until the size is used up: each
        // must fit in the value (whatever a given OpenEXR makes of one that
        // does not).
        std::int64_t used = 0;
        while (used < declared) {
            unsigned char b[4];
            if (used + 4 > declared || !f.read(reinterpret_cast<char*>(b), 4))
                return -1;
            const std::int64_t n = std::int32_t(le_uint32(b));
            if (n < 0 || used + 4 + n > declared)
                return -1;
            used += 4 + n;
            f.seekg(n, std::ios::cur);
        }
        return used;
    }
    if (type == "chlist") {
        // Per channel: name (up to 255 characters) and its NUL, pixel type
        // (4), pLinear and 3 reserved (4), x and y sampling (8); a NUL ends.
        std::int64_t used = 0;
        for (;;) {
            std::int64_t length = 0;
            for (char c; used + length < declared && f.get(c) && c != '\0';)
                ++length;
            if (used + length >= declared || length > 255)
                return -1;
            if (length == 0)
                return used + 1;
            used += length + 1 + 16;
            if (used > declared)
                return -1;
            f.seekg(16, std::ios::cur);
        }
    }
    if (type == "preview") {
        unsigned char b[8];
        if (declared < 8 || !f.read(reinterpret_cast<char*>(b), 8))
            return -1;
        const std::uint64_t w = le_uint32(b);
        const std::uint64_t h = le_uint32(b + 4);
        const double bytes = 8.0 + 4.0 * double(w) * double(h);
        return bytes > double(declared) ? -1 : std::int64_t(bytes);
    }
    return declared;
}

/// The same for an OpenEXR header: every attribute's declared size must fit in
/// the file (OpenEXR allocates it before reading the value: a 400-byte file
/// declaring a 2 GiB attribute costs as much). Walks the header(s): magic,
/// version, then per part "name\0 type\0 int32 size, value" until an empty
/// name; a multi-part file's list of headers ends with a second empty name.
static std::string
exr_header_problem(const std::string& path, double& declared_bytes, std::string& sizes)
{
    declared_bytes = 0;
    sizes.clear();
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    const std::streamoff size = f.tellg();
    f.seekg(0);
    unsigned char head[8] = {};
    if (!f.read(reinterpret_cast<char*>(head), 8) || head[0] != 0x76 || head[1] != 0x2f
        || head[2] != 0x31 || head[3] != 0x01)
        return {};
    const bool multipart = (head[5] & 0x10) != 0; // version flag bit 12
    auto read_string = [&](std::string& out) {
        out.clear();
        for (char c; f.get(c);) {
            if (c == '\0')
                return true;
            if (out.size() >= 255)
                return false;
            out.push_back(c);
        }
        return false;
    };
    // What each part's header declares: its data window, tile size and
    // channels (4 bytes a value as float + the file's own 2 or 4), summed
    // over the parts into declared_bytes before OpenEXR allocates its line
    // or tile buffers from them.
    auto read_int32 = [&](std::int64_t& v) {
        unsigned char b[4];
        if (!f.read(reinterpret_cast<char*>(b), 4))
            return false;
        v = std::int32_t(le_uint32(b));
        return true;
    };
    auto part_bytes = [&](std::int64_t w, std::int64_t h, std::int64_t tile_w, std::int64_t tile_h,
                          int nch, double per_pixel) {
        const double window
            = double(std::max<std::int64_t>(w, 0)) * double(std::max<std::int64_t>(h, 0)),
            tile
            = double(std::max<std::int64_t>(tile_w, 0)) * double(std::max<std::int64_t>(tile_h, 0));
        if (sizes.empty())
            sizes
                = OIIO::Strutil::fmt::format("{}x{}, {} channel{}", w, h, nch, nch == 1 ? "" : "s");
        return std::max(window, tile) * per_pixel;
    };
    for (int part = 0; part < 1 << 16; ++part) {
        std::string name, type;
        std::int64_t w = 0, h = 0, tile_w = 0, tile_h = 0;
        int nch = 0;
        double per_pixel = 0;
        if (!read_string(name))
            return "the OpenEXR header is truncated or corrupt (an attribute name runs past the "
                   "end of the file or beyond 255 characters)";
        if (name.empty()) {
            if (!multipart || part > 0)
                return {}; // end of the (last) header
            return "the OpenEXR header is empty";
        }
        for (;;) {
            if (!read_string(type))
                return "the OpenEXR header is truncated or corrupt (attribute '" + name + "')";
            unsigned char n[4];
            if (!f.read(reinterpret_cast<char*>(n), 4))
                return "the OpenEXR header is truncated (attribute '" + name + "')";
            const std::int64_t declared = std::int32_t(le_uint32(n));
            const std::int64_t left = std::int64_t(size) - std::int64_t(f.tellg());
            if (declared < 0 || declared > left)
                return "the OpenEXR attribute '" + name + "' (" + type + ") declares "
                    + std::to_string(declared) + " bytes but the file has " + std::to_string(left)
                    + " left (truncated or corrupt)";
            const std::streamoff value_at = f.tellg();
            // OpenEXR reads a value of a type it knows by the type, not by the
            // declared size, and goes on from where its reader stopped: a
            // size that disagrees puts its walk somewhere this one is not
            // (the image fuzzer's find: a chlist declaring 55 bytes that its
            // reader ends after 19, and OpenEXR then allocating 757 MB for an
            // "attribute" inside this one's value). Such a header is refused.
            const std::int64_t takes = exr_value_size(f, type, declared);
            if (takes != declared)
                return "the OpenEXR attribute '" + name + "' (" + type + ") declares "
                    + std::to_string(declared) + " bytes but its value takes "
                    + (takes < 0 ? std::string("more") : std::to_string(takes)) + " (corrupt)";
            f.clear();
            f.seekg(value_at);
            std::int64_t a = 0, b = 0, c = 0, d = 0;
            if (name == "dataWindow" && type == "box2i" && declared == 16 && read_int32(a)
                && read_int32(b) && read_int32(c) && read_int32(d)) {
                w = c - a + 1, h = d - b + 1;
                if (w <= 0 || h <= 0)
                    return "the OpenEXR data window (" + std::to_string(a) + "," + std::to_string(b)
                        + ")-(" + std::to_string(c) + "," + std::to_string(d)
                        + ") is empty or inverted (corrupt)";
            } else if (name == "tiles" && type == "tiledesc" && declared == 9 && read_int32(a)
                && read_int32(b)) {
                tile_w = std::uint32_t(a), tile_h = std::uint32_t(b);
            } else if (name == "channels" && type == "chlist") {
                // name\0, pixel type (int32: 0 uint, 1 half, 2 float), 12 more bytes; then \0.
                std::string channel;
                while (
                    f.tellg() < value_at + declared && read_string(channel) && !channel.empty()) {
                    if (!read_int32(a))
                        break;
                    ++nch;
                    per_pixel += 4.0 + (a == 1 ? 2.0 : 4.0);
                    f.seekg(12, std::ios::cur);
                }
            }
            f.clear();
            f.seekg(value_at + declared);
            if (!read_string(name))
                return "the OpenEXR header is truncated or corrupt";
            if (name.empty())
                break; // end of this part's header
        }
        declared_bytes += part_bytes(w, h, tile_w, tile_h, nch, per_pixel);
        if (!multipart)
            return {};
    }
    return {};
}

namespace {

// The format a file's first bytes identify, among the image formats a
// pipeline exchanges (OpenImageIO's format names); "" for none of them.
std::string
format_from_magic(const std::string& path)
{
    std::ifstream f(path, std::ios::binary);
    char b[16] = {};
    f.read(b, sizeof(b));
    const std::string head(b, size_t(std::max<std::streamsize>(0, f.gcount())));
    auto starts = [&](const char* magic, size_t n) {
        return head.size() >= n && std::memcmp(head.data(), magic, n) == 0;
    };
    if (starts("\x76\x2f\x31\x01", 4))
        return "openexr";
    if (starts("\x89PNG\r\n\x1a\n", 8))
        return "png";
    if (starts("\xff\xd8\xff", 3))
        return "jpeg";
    if (starts("II*\0", 4) || starts("MM\0*", 4) || starts("II+\0", 4) || starts("MM\0+", 4))
        return "tiff";
    if (starts("#?RADIANCE", 10) || starts("#?RGBE", 6))
        return "hdr";
    if (starts("SDPX", 4) || starts("XPDS", 4))
        return "dpx";
    if (starts("BM", 2))
        return "bmp";
    if (starts("GIF87a", 6) || starts("GIF89a", 6))
        return "gif";
    if (starts("8BPS", 4))
        return "psd";
    if (starts("RIFF", 4) && head.size() >= 12 && head.compare(8, 4, "WEBP") == 0)
        return "webp";
    if (head.size() >= 2 && head[0] == 'P' && std::strchr("123456Ff", head[1]) && head[1] != 0)
        return "pnm";
    return {};
}

} // namespace

std::string
image_reader_format(const std::string& path, std::string* error)
{
    // The reader the extension names, when it accepts the file. It is created
    // from the bare extension: given the path, OIIO 2.4's create() would itself
    // check the file and fall back through every reader.
    (void)OIIO::geterror();
    const std::string ext = fs::path(path).extension().string();
    if (auto by_name
        = ext.size() > 1 ? OIIO::ImageInput::create(ext.substr(1), /*do_open=*/false) : nullptr) {
        const std::string format = by_name->format_name();
        if (by_name->valid_file(path))
            return format;
    }
    (void)OIIO::geterror();
    // Else what the first bytes say. OpenImageIO's own fallback would open
    // the file with each of its readers in turn (camera raw, JPEG 2000 and
    // others that allocate before they look), on bytes none of them claims.
    if (std::string format = format_from_magic(path); !format.empty())
        return format;
    if (error)
        *error = "cannot read '" + path + "': "
            + (ext.empty() ? std::string("it has no extension")
                           : "its contents are not " + ext + " data")
            + ", and its first bytes match no image format DropletFX reads (OpenEXR, TIFF, PNG, "
              "JPEG, HDR, DPX, BMP, GIF, PSD, WebP, PNM)";
    return {};
}

// A GIF's logical screen (uint16 width and height after the signature):
// OpenImageIO 2.4's GIF reader allocates an RGBA canvas of it as it opens,
// with its byte count in an int. 0 when the file is not a GIF.
static double
gif_screen_pixels(const std::string& path, int& width, int& height)
{
    std::ifstream f(path, std::ios::binary);
    unsigned char b[10] = {};
    if (!f.read(reinterpret_cast<char*>(b), 10)
        || (std::memcmp(b, "GIF87a", 6) != 0 && std::memcmp(b, "GIF89a", 6) != 0))
        return 0;
    width = b[6] | b[7] << 8, height = b[8] | b[9] << 8;
    return double(width) * double(height);
}

// A DPX file's user data (its size a uint32 at byte 32 of the generic header,
// in the byte order the magic gives; the data after the 2048 bytes of fixed
// headers): OpenImageIO 2.4's DPX reader allocates the declared size as it
// opens and copies it into the image's metadata (the image fuzzer's find:
// 1.9 GB live from a 2 KB file). Empty when the file is not a DPX or its user
// data fits in it; else the reason.
static std::string
dpx_header_problem(const std::string& path)
{
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    const std::uint64_t size = std::uint64_t(std::max<std::streamoff>(0, f.tellg()));
    f.seekg(0);
    unsigned char b[36] = {};
    if (!f.read(reinterpret_cast<char*>(b), 36))
        return {};
    const bool big = std::memcmp(b, "SDPX", 4) == 0, little = std::memcmp(b, "XPDS", 4) == 0;
    if (!big && !little)
        return {};
    const std::uint32_t user = big ? std::uint32_t(b[32]) << 24 | std::uint32_t(b[33]) << 16
            | std::uint32_t(b[34]) << 8 | b[35]
                                   : std::uint32_t(b[35]) << 24 | std::uint32_t(b[34]) << 16
            | std::uint32_t(b[33]) << 8 | b[32];
    if (user == 0 || user == 0xFFFFFFFFu)
        return {};
    const std::uint64_t room = size > 2048 ? size - 2048 : 0;
    if (user > room)
        return "the DPX header declares " + std::to_string(user)
            + " bytes of user data but the file has " + std::to_string(room)
            + " after its 2048 bytes of headers (truncated or corrupt)";
    return {};
}

bool
check_image_header(const std::string& path, std::string* error)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    if (const std::string png = png_chunk_problem(path); !png.empty())
        return fail("cannot read '" + path + "': " + png);
    const std::string jpeg_bytes = read_if_jpeg(path); // both JPEG checks, one read
    if (const std::string jpeg = jpeg_segment_problem(jpeg_bytes); !jpeg.empty())
        return fail("cannot read '" + path + "': " + jpeg);
    if (const std::string dpx = dpx_header_problem(path); !dpx.empty())
        return fail("cannot read '" + path + "': " + dpx);
    double exr_bytes = 0;
    std::string exr_sizes;
    if (const std::string exr = exr_header_problem(path, exr_bytes, exr_sizes); !exr.empty())
        return fail("cannot read '" + path + "': " + exr);
    int gif_w = 0, gif_h = 0;
    if (const double pixels = gif_screen_pixels(path, gif_w, gif_h); pixels > 0) {
        const std::string screen = std::to_string(gif_w) + "x" + std::to_string(gif_h);
        if (pixels * 4 > double(std::numeric_limits<int>::max()))
            return fail("cannot read '" + path + "': its GIF screen of " + screen
                + " pixels is more than OpenImageIO's GIF reader can hold (2 GiB of RGBA)");
        if (std::string why; !check_memory(pixels * 4 * (4 + 1),
                "reading '" + path + "' (" + screen + ", 4 channels, as float)", &why))
            return fail(why);
    }
    // OpenEXR allocates line or tile buffers from the header as it opens.
    if (std::string why; exr_bytes > 0
        && !check_memory(exr_bytes, "reading '" + path + "' (" + exr_sizes + ", as float)", &why))
        return fail(why);
    // OIIO's own size limit (limits:imagesize_MB) would answer first for the
    // largest headers, with advice to raise an attribute no user can reach:
    // lifted for this open, the budget below decides and says so.
    int oiio_limit = 0;
    OIIO::getattribute("limits:imagesize_MB", oiio_limit);
    OIIO::attribute("limits:imagesize_MB", std::numeric_limits<int>::max());
    std::string reader_error;
    const std::string reader = image_reader_format(path, &reader_error);
    if (reader.empty()) {
        OIIO::attribute("limits:imagesize_MB", oiio_limit);
        return fail(reader_error);
    }
    auto in = OIIO::ImageInput::create(reader);
    OIIO::ImageSpec opened;
    if (in && !in->open(path, opened)) {
        const std::string why = in->geterror();
        in.reset();
        OIIO::attribute("limits:imagesize_MB", oiio_limit);
        return fail("cannot read '" + path + "' (as " + reader
            + "): " + (why.empty() ? std::string("the reader refused it") : why));
    }
    OIIO::attribute("limits:imagesize_MB", oiio_limit);
    if (!in) {
        std::string why = OIIO::geterror();
        if (why.empty())
            why = "not an image file OpenImageIO can read";
        return fail("cannot read '" + path + "': " + why);
    }
    // Every subimage (and MIP level) the header declares, as float: the sum
    // is what reading all of them would take; the first alone is what is read.
    double total = 0;
    std::string sizes;
    const int max_subimages = 4096; // a hostile header could declare millions
    for (int s = 0; s < max_subimages; ++s) {
        for (int m = 0; m < 64; ++m) {
            OIIO::ImageSpec spec;
            if (!in->seek_subimage(s, m))
                break;
            spec = in->spec();
            if (spec.width < 0 || spec.height < 0 || spec.depth < 0 || spec.nchannels < 0)
                return fail("'" + path + "' has a header with a negative size");
            // No pixels costs nothing by the budget, but a reader may still
            // size buffers from the other dimension (the image fuzzer's 0 x
            // 2015101505 DPX): refused before any pixel buffer exists.
            if (spec.width == 0 || spec.height == 0 || spec.nchannels == 0)
                return fail("'" + path + "' has no pixels (" + std::to_string(spec.width) + "x"
                    + std::to_string(spec.height) + ", " + std::to_string(spec.nchannels)
                    + " channels)");
            const double bytes = double(spec.width) * double(spec.height)
                * double(std::max(1, spec.depth)) * double(spec.nchannels)
                * (4.0 + double(spec.format.size())); // the float copy and the file's own
            total += bytes;
            if (sizes.empty())
                sizes = OIIO::Strutil::fmt::format("{}x{}, {} channel{}", spec.width, spec.height,
                    spec.nchannels, spec.nchannels == 1 ? "" : "s");
        }
        if (!in->seek_subimage(s + 1, 0))
            break;
    }
    const std::string format_name = in->format_name();
    in->close();
    (void)OIIO::geterror(); // a failed seek past the last subimage is not an error
    std::string why;
    if (!check_memory(total, "reading '" + path + "' (" + sizes + ", as float)", &why))
        return fail(why);
    if (format_name == "jpeg" && !jpeg_is_complete(jpeg_bytes))
        return fail("cannot read '" + path
            + "': the JPEG data is truncated (no end-of-image marker after the last scan)");
    return true;
}

bool
read_item(const std::string& path, const ColorContext& color,
    const std::string& colorspace_override, Item& out, std::string* error, MeshFrame frame)
{
    ReadOptions options;
    options.colorspace = colorspace_override;
    options.frame = frame;
    return read_item(path, color, options, out, error, nullptr);
}

namespace {

bool read_item_unguarded(const std::string& path, const ColorContext& color,
    const ReadOptions& options, Item& out, std::string* error, std::vector<std::string>* warnings);

} // namespace

bool
read_item(const std::string& path, const ColorContext& color, const ReadOptions& options, Item& out,
    std::string* error, std::vector<std::string>* warnings)
{
    // A reader that throws (OpenImageIO 2.4's GIF reader on a hostile
    // screen size, an importer running out of memory) is an error naming the
    // file, not the end of the process.
    try {
        return read_item_unguarded(path, color, options, out, error, warnings);
    } catch (const std::exception& e) {
        if (error)
            *error = "cannot read '" + path + "': the reader failed (" + e.what() + ")";
    } catch (...) {
        if (error)
            *error = "cannot read '" + path + "': the reader failed (an unknown exception)";
    }
    out = Item();
    return false;
}

namespace {

bool
read_item_unguarded(const std::string& path, const ColorContext& color, const ReadOptions& options,
    Item& out, std::string* error, std::vector<std::string>* warnings)
{
    auto fail = [&](const std::string& why) {
        if (error)
            *error = why;
        return false;
    };
    std::error_code ec;
    if (!fs::exists(path, ec))
        return fail("cannot read '" + path + "': file does not exist");
    if (fs::is_directory(path, ec))
        return fail("cannot read '" + path + "': it is a folder");
    std::string why;
    // Before OIIO opens it: a FIFO would block, a hostile header would make
    // the reader allocate (or overflow) before any check of ours.
    if (!check_input_file(path, &why))
        return fail(why);
    if (is_mesh_import_file(path)) {
        MeshList meshes;
        if (!read_meshes(path, meshes, &why, options.frame))
            return fail(why);
        out = Item::mesh(std::move(meshes), path);
        return true;
    }
    if (!check_image_header(path, &why))
        return fail(why);
    // ImageBuf takes its size from the process-wide ImageCache, which keeps
    // the header of every file it has seen by name: a file rewritten since it
    // was last read (an -o read back by -i, a Python script re-reading its own
    // output) would be read into a buffer sized for the old header, and the
    // reader would write past its end. Forget what the cache knows first.
    OIIO::ImageCache::create(/*shared=*/true)->invalidate(OIIO::ustring(path), /*force=*/true);
    auto buf = std::make_shared<ImageBuf>(path);
    // Subimages (EXR parts): the first unless asked; more than one is said.
    const int nsubimages = buf->nsubimages();
    (void)OIIO::geterror();
    int subimage = options.subimage;
    if (!options.subimage_name.empty()) {
        subimage = -1;
        for (int s = 0; s < nsubimages && subimage < 0; ++s) {
            ImageBuf probe(path);
            if (probe.init_spec(path, s, 0)
                && probe.spec().get_string_attribute("oiio:subimagename") == options.subimage_name)
                subimage = s;
        }
        if (subimage < 0)
            return fail("'" + path + "' has no subimage named '" + options.subimage_name + "' ("
                + std::to_string(nsubimages) + " subimage" + (nsubimages == 1 ? "" : "s") + ")");
    }
    if (subimage < 0 || subimage >= std::max(1, nsubimages))
        return fail("'" + path + "' has no subimage " + std::to_string(subimage) + " (it has "
            + std::to_string(nsubimages) + ", numbered from 0)");
    if (nsubimages > 1 && options.warn_subimages && warnings)
        warnings->push_back(OIIO::Strutil::fmt::format(
            "'{}' has {} subimages (parts); only subimage {} is read (select another with "
            "--subimage N or NAME)",
            path, nsubimages, subimage));
    // Pixels are read as float. OIIO's converting read of scanlines goes
    // through a scratch buffer of about 64 MiB whatever the image's size
    // (ImageInput::read_scanlines; ImageBuf::read always asks for a type, so
    // it always converts): an image whose file pixels take less than that is
    // read in the file's type by its reader and converted after, which peaks
    // no higher and allocates only what the image needs (under
    // AddressSanitizer the large allocation was most of a read's time).
    bool read_ok = false;
    std::shared_ptr<ImageBuf> file_pixels;
    if (buf->init_spec(path, subimage, 0)) {
        const OIIO::ImageSpec& file_spec = buf->nativespec();
        if (file_spec.format != OIIO::TypeFloat && file_spec.channelformats.empty()
            && !file_spec.deep && file_spec.width > 0 && file_spec.height > 0
            && file_spec.nchannels > 0 && file_spec.image_bytes(true) <= (std::uint64_t(1) << 26)) {
            file_pixels = std::make_shared<ImageBuf>(path, file_spec, OIIO::InitializePixels::No);
            auto in = OIIO::ImageInput::open(path);
            read_ok = in
                && in->read_image(subimage, 0, 0, file_spec.nchannels, TypeDesc::UNKNOWN,
                    file_pixels->localpixels());
            if (in && in->has_error())
                file_pixels->errorfmt("{}", in->geterror());
        }
    }
    if (!file_pixels)
        read_ok = buf->read(subimage, 0, /*force=*/true, OIIO::TypeFloat);
    // Readers report truncated or corrupt data (a JPEG cut short, a PNG whose
    // rows stop early) as errors on the buffer or the global OIIO error, and
    // may still return true: either is an error here.
    std::string oiio_error = file_pixels
        ? (file_pixels->has_error() ? file_pixels->geterror() : std::string())
        : (buf->has_error() ? buf->geterror() : std::string());
    const std::string global_error = OIIO::geterror();
    if (oiio_error.empty())
        oiio_error = global_error;
    if (!read_ok || !oiio_error.empty())
        return fail("cannot read '" + path
            + "': " + (oiio_error.empty() ? std::string("the reader failed") : oiio_error));
    const OIIO::ImageSpec& spec = buf->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
        return fail("'" + path + "' has no pixels (" + std::to_string(spec.width) + "x"
            + std::to_string(spec.height) + ", " + std::to_string(spec.nchannels) + " channels)");
    const TypeDesc file_format = buf->nativespec().format;
    const std::string wanted = options.colorspace.empty()
        ? identify_colorspace(buf->nativespec(), file_format, buf->file_format_name(), color,
            warnings, "'" + path + "'")
        : options.colorspace;
    const std::string resolved = color.resolve(wanted);
    if (resolved.empty())
        return fail("'" + path + "': unknown colour space '" + wanted
            + "' (known: " + OIIO::Strutil::join(color.colorspace_names(), ", ") + ")");
    if (file_pixels) {
        // Same name and metadata as ImageBuf::read gives; float pixels (what
        // OIIO's own conversion gives, bit for bit).
        OIIO::ImageSpec float_spec = buf->spec();
        float_spec.set_format(OIIO::TypeFloat);
        auto converted = std::make_shared<ImageBuf>(path, float_spec, OIIO::InitializePixels::No);
        if (!converted->copy_pixels(*file_pixels))
            return fail("cannot read '" + path + "': " + converted->geterror());
        buf = converted;
    }
    out = Item();
    out.image = buf;
    out.colorspace = resolved;
    out.source = path;
    return true;
}

} // namespace

bool
read_item(const std::string& path, const ColorContext& color,
    const std::string& colorspace_override, Item& out, std::string* error)
{
    return read_item(path, color, colorspace_override, out, error, MeshFrame::YUp);
}

bool
ensure_scene_linear(Item& item, const ColorContext& color, std::string* error, int nthreads)
{
    // Float first, then the colour conversion: files are read as float
    // (read_item), and pixels of another type handed over by a host (a uint8
    // numpy array in Python) become float the same way, so they convert to
    // the same bits as the same pixels read from a file.
    if (!ensure_float_data(item, error))
        return false;
    if (item.is_data || item.colorspace == color.scene_linear() || color.is_data(item.colorspace)) {
        if (!item.is_data)
            item.colorspace = color.scene_linear();
        return true;
    }
    auto converted = std::make_shared<ImageBuf>();
    if (!color.convert(
            *converted, *item.image, item.colorspace, color.scene_linear(), error, nthreads))
        return false;
    item.image = converted;
    item.colorspace = color.scene_linear();
    return true;
}

bool
ensure_float_data(Item& item, std::string* error)
{
    if (!item.image) {
        if (error)
            *error = "'" + item.source + "' is a mesh, not an image";
        return false;
    }
    if (item.image->spec().format != OIIO::TypeFloat) {
        auto copy = std::make_shared<ImageBuf>();
        copy->copy(*item.image, OIIO::TypeFloat);
        item.image = copy;
    }
    return true;
}

bool
write_image_file(const ImageBuf& buf, const std::string& file, const std::string& target,
    TypeDesc type, std::string* error)
{
    // The writer is chosen by the target's extension (the temporary keeps it).
    auto out = OIIO::ImageOutput::create(target);
    if (!out) {
        std::string why = OIIO::geterror();
        if (why.empty())
            why = "no image writer for the extension '" + extension_of(target) + "'";
        if (error)
            *error = "cannot write '" + target + "': " + why
                + " (images: .exr, .tif, .png, .jpg, ...; meshes: .obj, .ply)";
        return false;
    }
    out.reset();
    ImageBuf& writable = const_cast<ImageBuf&>(buf); // write() is logically const
    // A channel the image pins to a type (spec.channelformats, not TypeUnknown)
    // keeps it whatever `type` says: an integer id stays float in a half file.
    const std::vector<TypeDesc>& pinned = buf.spec().channelformats;
    if (!pinned.empty()) {
        std::vector<TypeDesc> formats(
            size_t(buf.nchannels()), type != OIIO::TypeUnknown ? type : buf.spec().format);
        for (size_t c = 0; c < formats.size() && c < pinned.size(); ++c)
            if (pinned[c] != OIIO::TypeUnknown)
                formats[c] = pinned[c];
        writable.set_write_format(formats);
        type = OIIO::TypeUnknown;
    }
    if (!writable.write(file, type) || writable.has_error()) {
        std::string why = writable.geterror();
        if (why.empty())
            why = OIIO::geterror();
        if (error)
            *error = "cannot write '" + target + "': " + (why.empty() ? "the writer failed" : why);
        return false;
    }
    return true;
}

bool
check_latlong_panorama(const ImageBuf& image, const std::string& role, std::string* error)
{
    const OIIO::ImageSpec& spec = image.spec();
    if (spec.width > 0 && spec.height > 0 && spec.width == 2 * spec.height)
        return true;
    if (error)
        *error = OIIO::Strutil::fmt::format(
            "{} is {}x{}, not a 2:1 lat-long panorama (width = 2 x height)", role, spec.width,
            spec.height);
    return false;
}

bool
write_image_atomic(const ImageBuf& buf, const std::string& path, TypeDesc type, std::string* error)
{
    const fs::path target(path);
    const std::string tmp = temporary_path_for(path);
    install_temporary_cleanup();
    register_temporary(tmp);
    std::error_code ec;
    std::string why;
    const bool ok = write_image_file(buf, tmp, path, type, &why);
    if (!ok) {
        if (error)
            *error = why;
        fs::remove(tmp, ec);
        unregister_temporary(tmp);
        return false;
    }
    fs::rename(tmp, target, ec);
    unregister_temporary(tmp);
    if (ec) {
        if (error)
            *error = "cannot write '" + path + "': " + ec.message();
        fs::remove(tmp, ec);
        return false;
    }
    return true;
}

namespace {

// write_item's steps, in its order.

// A mesh list to OBJ / PLY (options.write_to: the file's real name).
WriteResult
write_mesh_item(
    const Item& item, const std::string& path, const std::string& ext, const WriteOptions& options)
{
    WriteResult result;
    if (!item.is_mesh()) {
        result.error = "cannot write '" + path
            + "': the top of the stack is an image, "
              "and ."
            + ext.substr(1) + " holds meshes";
        return result;
    }
    if (!is_mesh_file(path)) {
        result.error = "cannot write '" + path
            + "': the top of the stack is a mesh list; write it to .obj or .ply";
        return result;
    }
    result.ok = options.write_to.empty()
        ? write_meshes(*item.meshes, path, &result.error)
        : write_meshes_file(*item.meshes, options.write_to, path, &result.error);
    result.written = result.ok;
    return result;
}

// The output pixel type: -d TYPE (else uint8 for a display format, else
// float), then -d CHAN=TYPE per channel (`channel_formats`, empty without).
// False with the message on `result`.
bool
output_types(const Item& item, const std::string& path, const WriteOptions& options, TypeDesc& type,
    int& bits, std::vector<TypeDesc>& channel_formats, WriteResult& result)
{
    type = OIIO::TypeFloat;
    bits = 0;
    std::string why;
    if (!options.datatype.empty()) {
        if (!parse_datatype(options.datatype, type, bits, &why)) {
            result.error = "cannot write '" + path + "': " + why;
            return false;
        }
    } else if (is_display_format(path)) {
        type = OIIO::TypeUInt8;
    }
    if (!options.channel_types.empty()) {
        const OIIO::ImageSpec& in = item.image->spec();
        channel_formats.assign(size_t(in.nchannels), type);
        for (const auto& [name, text] : options.channel_types) {
            const int c = in.channelindex(name);
            TypeDesc t;
            int channel_bits = 0;
            if (c < 0) {
                result.error = "cannot write '" + path + "': -d " + name + "=" + text
                    + ": the image has no channel '" + name
                    + "' (channels: " + OIIO::Strutil::join(in.channelnames, ",") + ")";
                return false;
            }
            if (!parse_datatype(text, t, channel_bits, &why)) {
                result.error = "cannot write '" + path + "': -d " + name + "=" + text + ": " + why;
                return false;
            }
            channel_formats[size_t(c)] = t;
        }
    }
    return true;
}

// The pixels as the file holds them, tagged: a display format through the
// config's display/view, an integer TIFF sRGB-encoded, anything else as it is.
// False with the message on `result`; a colour space the file cannot record
// is a warning on `result`.
bool
encode_for_file(ImageBuf& out, const Item& item, const std::string& path, TypeDesc type,
    const ColorContext& color, const WriteOptions& options, WriteResult& result)
{
    const bool colour = !item.is_data && !color.is_data(item.colorspace);
    const std::string srgb = color.resolve("sRGB");
    // Integer TIFF holds display-referred code values: OIIO records only
    // "sRGB" in TIFF (Exif:ColorSpace = 1) and reads an untagged integer
    // TIFF back as sRGB, so colour goes in sRGB-encoded and tagged.
    const bool integer_tiff = colour && is_tiff(path) && !type.is_floating_point() && !srgb.empty();
    if (colour && is_display_format(path)) {
        // Display-referred file: through the config's display/view.
        if (!color.to_display(
                out, *item.image, item.colorspace, options.display, options.view, &result.error))
            return false;
    } else if (integer_tiff) {
        if (!color.convert(out, *item.image, item.colorspace, srgb, &result.error))
            return false;
    } else {
        out.copy(*item.image);
    }
    OIIO::ImageSpec& spec = out.specmod();
    if (colour && (is_display_format(path) || integer_tiff)) {
        Item encoded = item;
        encoded.colorspace = srgb.empty() ? item.colorspace : srgb;
        tag_colorspace(spec, encoded, color);
        spec.attribute("oiio:ColorSpace", "sRGB");
    } else {
        tag_colorspace(spec, item, color);
        if (colour && is_tiff(path) && item.colorspace != color.scene_linear())
            result.warning = "'" + path + "' cannot record the colour space '" + item.colorspace
                + "' (TIFF keeps only sRGB): it reads back as scene_linear '" + color.scene_linear()
                + "'; use EXR to keep it";
    }
    return true;
}

// Provenance, as oiiotool: Software is this run, the history appended.
void
set_provenance(OIIO::ImageSpec& spec, const WriteOptions& options)
{
    if (!options.software.empty())
        spec.attribute("Software", options.software);
    if (!options.history.empty()) {
        std::string history = spec.get_string_attribute("Exif:ImageHistory");
        if (!OIIO::Strutil::iends_with(history, options.history)) {
            if (!history.empty() && !OIIO::Strutil::ends_with(history, "\n"))
                history += "\n";
            history += options.history;
            spec.attribute("Exif:ImageHistory", history);
        }
    }
}

// The compression: an EXR's checked against the names OpenEXR knows (its
// writer takes an unknown name for zip without a word), zip by default.
// False with the message on `result`.
bool
set_compression(OIIO::ImageSpec& spec, const std::string& path, const WriteOptions& options,
    WriteResult& result)
{
    if (is_exr(path)) {
        const std::string name
            = OIIO::Strutil::lower(options.compression.substr(0, options.compression.find(':')));
        static const char* known[]
            = { "", "none", "rle", "zip", "zips", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab" };
        if (std::find(std::begin(known), std::end(known), name) == std::end(known)) {
            result.error = "cannot write '" + path + "': unknown EXR compression '"
                + options.compression + "' (use none, rle, zip, zips, piz, pxr24, b44, b44a, "
                + "dwaa[:level] or dwab[:level])";
            return false;
        }
        spec.attribute("compression", options.compression.empty() ? "zip" : options.compression);
    } else if (!options.compression.empty())
        spec.attribute("compression", options.compression);
    return true;
}

// Tiles: as asked, else as the file the pixels came from.
void
set_tiles(ImageBuf& out, const Item& item, const WriteOptions& options)
{
    int tile_width = options.tile_width, tile_height = options.tile_height;
    if (!options.scanline && tile_width <= 0) {
        tile_width = item.image->nativespec().tile_width;
        tile_height = item.image->nativespec().tile_height;
    }
    if (!options.scanline && tile_width > 0 && tile_height > 0)
        out.set_write_tiles(tile_width, tile_height, 1);
    else
        out.set_write_tiles(0, 0, 0);
}

} // namespace

WriteResult
write_item(const Item& item, const std::string& path, const ColorContext& color,
    const WriteOptions& options)
{
    WriteResult result;
    const fs::path target(path);
    const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) {
        result.error = "cannot write '" + path + "': folder '" + dir.string() + "' does not exist";
        return result;
    }
    if (fs::is_directory(target, ec)) {
        result.error = "cannot write '" + path + "': it is a folder";
        return result;
    }
    remove_stale_temporaries(dir.string());
    if (options.no_clobber && fs::exists(target, ec)) {
        result.ok = true;
        result.warning = path + " already exists, not overwriting.";
        return result;
    }
    const std::string ext = extension_of(path);

    // Meshes go to OBJ / PLY; images never do.
    if (item.is_mesh() || is_mesh_import_file(path))
        return write_mesh_item(item, path, ext, options);

    TypeDesc type;
    int bits = 0;
    std::vector<TypeDesc> channel_formats;
    if (!output_types(item, path, options, type, bits, channel_formats, result))
        return result;

    ImageBuf out;
    if (!encode_for_file(out, item, path, type, color, options, result))
        return result;
    OIIO::ImageSpec& spec = out.specmod();
    if (bits)
        spec.attribute("oiio:BitsPerSample", bits);
    set_provenance(spec, options);
    if (!set_compression(spec, path, options, result))
        return result;
    set_tiles(out, item, options);
    if (!channel_formats.empty()) {
        out.set_write_format(channel_formats);
        type = OIIO::TypeUnknown;
    }

    std::string error;
    if (!options.write_to.empty() ? !write_image_file(out, options.write_to, path, type, &error)
                                  : !write_image_atomic(out, path, type, &error)) {
        result.error = error;
        return result;
    }
    result.ok = result.written = true;
    return result;
}

} // namespace dfx
