// SPDX-License-Identifier: Apache-2.0
#include <dfx/image_io.h>

#include <unistd.h>

#include <filesystem>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/strutil.h>

#include <dfx/color.h>
#include <dfx/mesh.h>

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

std::string
temporary_path_for(const fs::path& target)
{
    const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
    return (dir
        / ("." + target.stem().string() + ".dfxtmp" + std::to_string(getpid())
            + target.extension().string()))
        .string();
}

} // namespace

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

void
tag_colorspace(OIIO::ImageSpec& spec, const Item& item, const ColorContext& color)
{
    if (!item.is_data && !color.is_data(item.colorspace)) {
        spec.attribute("oiio:ColorSpace", item.colorspace);
        spec.attribute("colorInteropID", color.interop_id(item.colorspace));
        spec.attribute("dfx:ColorSpace", item.colorspace);
        Chromaticities c;
        if (color.chromaticities(item.colorspace, c))
            spec.attribute("chromaticities", TypeDesc(TypeDesc::FLOAT, 8), c.xy);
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
is_display_format(const std::string& path)
{
    const std::string ext = extension_of(path);
    return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".gif" || ext == ".bmp"
        || ext == ".webp";
}

bool
read_item(const std::string& path, const ColorContext& color,
    const std::string& colorspace_override, Item& out, std::string* error)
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
    if (is_mesh_file(path)) {
        MeshList meshes;
        std::string why;
        if (!read_meshes(path, meshes, &why))
            return fail(why);
        out = Item::mesh(std::move(meshes), path);
        return true;
    }
    auto buf = std::make_shared<ImageBuf>(path);
    if (!buf->read(0, 0, /*force=*/true, OIIO::TypeFloat) || buf->has_error())
        return fail("cannot read '" + path + "': " + buf->geterror());
    const OIIO::ImageSpec& spec = buf->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
        return fail("'" + path + "' has no pixels (" + std::to_string(spec.width) + "x"
            + std::to_string(spec.height) + ", " + std::to_string(spec.nchannels) + " channels)");
    const TypeDesc file_format = buf->nativespec().format;
    const std::string wanted = colorspace_override.empty()
        ? colorspace_from_metadata(buf->nativespec(), file_format)
        : colorspace_override;
    const std::string resolved = color.resolve(wanted);
    if (resolved.empty())
        return fail("'" + path + "': unknown colour space '" + wanted
            + "' (known: " + OIIO::Strutil::join(color.colorspace_names(), ", ") + ")");
    out = Item();
    out.image = buf;
    out.colorspace = resolved;
    out.source = path;
    return true;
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
write_image_atomic(const ImageBuf& buf, const std::string& path, TypeDesc type, std::string* error)
{
    const fs::path target(path);
    const std::string tmp = temporary_path_for(target);
    ImageBuf& writable = const_cast<ImageBuf&>(buf); // write() is logically const
    const bool ok = writable.write(tmp, type);
    std::error_code ec;
    if (!ok) {
        if (error)
            *error = "cannot write '" + path + "': " + writable.geterror();
        fs::remove(tmp, ec);
        return false;
    }
    fs::rename(tmp, target, ec);
    if (ec) {
        if (error)
            *error = "cannot write '" + path + "': " + ec.message();
        fs::remove(tmp, ec);
        return false;
    }
    return true;
}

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
    if (options.no_clobber && fs::exists(target, ec)) {
        result.ok = true;
        result.warning = path + " already exists, not overwriting.";
        return result;
    }
    const std::string ext = extension_of(path);

    // Meshes go to OBJ / PLY; images never do.
    if (item.is_mesh() || is_mesh_file(path)) {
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
        result.ok = write_meshes(*item.meshes, path, &result.error);
        result.written = result.ok;
        return result;
    }

    // Output pixel type.
    TypeDesc type = OIIO::TypeFloat;
    if (!options.datatype.empty()) {
        type = TypeDesc(options.datatype);
        if (type == OIIO::TypeUnknown) {
            result.error = "unknown output data type '" + options.datatype
                + "' (use uint8, uint16, half or float)";
            return result;
        }
    } else if (is_display_format(path)) {
        type = OIIO::TypeUInt8;
    }

    ImageBuf out;
    const bool colour = !item.is_data && !color.is_data(item.colorspace);
    if (colour && is_display_format(path)) {
        // Display-referred file: through the config's display/view.
        if (!color.to_display(
                out, *item.image, item.colorspace, options.display, options.view, &result.error))
            return result;
    } else {
        out.copy(*item.image);
    }
    OIIO::ImageSpec& spec = out.specmod();
    if (colour && is_display_format(path))
        spec.attribute("oiio:ColorSpace", "sRGB");
    else
        tag_colorspace(spec, item, color);
    if (is_exr(path))
        spec.attribute("compression", options.compression.empty() ? "zip" : options.compression);
    else if (!options.compression.empty())
        spec.attribute("compression", options.compression);

    std::string error;
    if (!write_image_atomic(out, path, type, &error)) {
        result.error = error;
        return result;
    }
    result.ok = result.written = true;
    return result;
}

} // namespace dfx
