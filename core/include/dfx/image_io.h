// SPDX-License-Identifier: Apache-2.0
// Reading images onto the stack and writing stack items to files.
//
// Reading: pixels are always float. The colour space comes from --iscolorspace,
// else the file's `colorInteropID` / `dfx:ColorSpace` string, else
// `oiio:ColorSpace`, else scene_linear for float files and sRGB for 8-bit ones.
// Colour images are converted to scene_linear when an operator takes them as a
// colour input (never for data inputs).
//
// Writing: to a temporary file beside the target, then rename, so a failed
// write leaves nothing behind. EXR is float unless asked otherwise, with
// `chromaticities` and `colorInteropID` written explicitly (OIIO 2.4 drops
// oiio:ColorSpace on EXR write). PNG/JPEG/TIFF-8 colour images go through the
// config's display/view. Data images are written as they are. Mesh items go
// to .obj or .ply, and are read from .obj, .ply, .gltf and .glb.
#pragma once

#include <string>
#include <vector>

#include <dfx/mesh.h>
#include <dfx/operator.h>

namespace dfx {

class ColorContext;

/// True when `path` is a regular file this process may read; otherwise false
/// with "cannot read 'x': not a regular file (a FIFO)" and the like. Every
/// file DropletFX reads (images, placements, configs) goes through it first:
/// a FIFO or a device would block or never end.
bool check_input_file(const std::string& path, std::string* error);

/// Open only the header of image `path` and check what reading it would
/// allocate (every subimage and MIP level, width × height × depth × channels
/// × (4 + the file's bytes per value)) against the memory budget
/// (dfx/budget.h), before any pixel is read.
bool check_image_header(const std::string& path, std::string* error);
/// The OpenImageIO format a file is read as: the one its extension names
/// when that reader accepts the file, else the one its first bytes identify
/// (OpenEXR, TIFF, PNG, JPEG, HDR, DPX, BMP, GIF, PSD, WebP, PNM); "" with a
/// message naming the file otherwise (docs/design.md §14).
std::string image_reader_format(const std::string& path, std::string* error);

/// Read `path` as float. `colorspace_override` is --iscolorspace (may be
/// empty). The item is tagged with its resolved colour space; pixels are not
/// converted yet. Fails on a missing/unreadable/truncated file (a reader's
/// warning about truncated data is an error), anything but a regular file, a
/// header over the memory budget, an empty image or an unknown colour-space
/// name. A .obj, .ply, .gltf or .glb file is read as a mesh list, turned by
/// `frame` and checked (dfx/mesh.h read_meshes).
bool read_item(const std::string& path, const ColorContext& color,
    const std::string& colorspace_override, Item& out, std::string* error, MeshFrame frame);
bool read_item(const std::string& path, const ColorContext& color,
    const std::string& colorspace_override, Item& out, std::string* error);

struct ReadOptions {
    std::string colorspace; ///< --iscolorspace / -i:colorspace= (may be empty)
    int subimage = 0; ///< which subimage (EXR part) to read
    std::string subimage_name; ///< or by its name (oiio:subimagename), when set
    /// Warn when the file has more than one subimage (dfxtool turns it off
    /// when --subimage follows the read).
    bool warn_subimages = true;
    /// A mesh file's up axis (-i:frame=zup turns a Z-up file to +Y up).
    MeshFrame frame = MeshFrame::YUp;
};

/// read_item with options; `warnings` (optional) receives what the reader
/// noticed: more than one subimage (naming the file and the count), a
/// colour tag that names no space of the config.
bool read_item(const std::string& path, const ColorContext& color, const ReadOptions& options,
    Item& out, std::string* error, std::vector<std::string>* warnings);

/// The colour space an image's metadata records, resolved in `color`, most
/// specific first (docs/design.md §16): `colorInteropID` (a name of the
/// config, else for a linear id the config's space with its primaries),
/// `dfx:ColorSpace`, EXR `chromaticities` of floating-point data (the
/// config's linear space with those primaries and white: ColorContext::
/// identify), `oiio:ColorSpace` (not for OpenEXR, whose reader always says
/// "Linear"), else scene_linear for floating point and sRGB otherwise.
/// `file_format` is OIIO's format name ("openexr", "tiff", ...); a tag that
/// names nothing is a warning prefixed with `what`. An unresolvable
/// dfx:ColorSpace or oiio:ColorSpace is returned as it is, for the caller's
/// error.
std::string identify_colorspace(const OIIO::ImageSpec& spec, OIIO::TypeDesc format,
    const std::string& file_format, const ColorContext& color, std::vector<std::string>* warnings,
    const std::string& what);

/// The colour space an image's metadata records, most specific first:
/// `colorInteropID`, `dfx:ColorSpace`, `oiio:ColorSpace`; else "scene_linear"
/// when `format` (the file's or the caller's pixel type) is floating point and
/// "sRGB" otherwise. Not resolved against a config.
std::string colorspace_from_metadata(const OIIO::ImageSpec& spec, OIIO::TypeDesc format);

/// Record an item's colour space in `spec` the way files carry it and
/// colorspace_from_metadata() reads it back: `oiio:ColorSpace`,
/// `colorInteropID`, `dfx:ColorSpace` (and EXR `chromaticities` when known);
/// data images get "data" / "raw" and no chromaticities.
void tag_colorspace(OIIO::ImageSpec& spec, const Item& item, const ColorContext& color);

/// Make a colour item scene-linear float (no-op if it already is).
bool ensure_scene_linear(
    Item& item, const ColorContext& color, std::string* error, int nthreads = 0);
/// Make an item float data (drops the colour tag; pixel values unchanged).
bool ensure_float_data(Item& item, std::string* error);

/// oiiotool's -d names (uint8, sint8, uint10, uint12, uint16, sint16,
/// uint32, sint32, half, float, double) → the pixel type; `bits` is 10 or 12
/// for uint10/uint12 (stored as uint16 with oiio:BitsPerSample), else 0.
bool parse_datatype(const std::string& text, OIIO::TypeDesc& type, int& bits, std::string* error);

struct WriteOptions {
    /// -d: "" (float for EXR/TIFF, uint8 for display formats), or any of
    /// oiiotool's types: uint8, sint8, uint10, uint12, uint16, sint16,
    /// uint32, sint32, half, float, double (uint10/12 are uint16 with
    /// oiio:BitsPerSample, for the formats that keep it: TIFF, DPX).
    std::string datatype;
    /// -d CHAN=TYPE: per-channel types by channel name, over `datatype`.
    std::vector<std::pair<std::string, std::string>> channel_types;
    /// Tiles: --tile W H / -o:tile=WxH; 0 = as the input (a tiled file read
    /// is written tiled with its tile size), `scanline` forces scanlines.
    int tile_width = 0, tile_height = 0;
    bool scanline = false;
    /// Provenance, as oiiotool: `Software` is set to `software` and
    /// `history` is appended to Exif:ImageHistory (unless it already ends
    /// with it). Empty: neither is touched.
    std::string software, history;
    std::string compression; ///< EXR: "zip", "piz", "dwaa:45", ...; "" = zip
    std::string display, view; ///< for display-referred outputs; "" = default
    bool no_clobber = false;
    /// When set, write exactly this file (a temporary of dfx::OutputCommit,
    /// renamed by the caller) instead of a temporary renamed at once.
    std::string write_to;
};

/// Result of a write: `written` is false when --no-clobber skipped it
/// (with `warning` set), which is not an error.
struct WriteResult {
    bool ok = false;
    bool written = false;
    std::string error, warning;
};

WriteResult write_item(const Item& item, const std::string& path, const ColorContext& color,
    const WriteOptions& options);

/// Write any ImageBuf atomically (temporary file + rename) with OIIO's writer.
bool write_image_atomic(
    const OIIO::ImageBuf& buf, const std::string& path, OIIO::TypeDesc type, std::string* error);

/// True for .obj and .ply (the mesh files write_item writes; read_item also
/// reads .gltf and .glb, dfx/mesh.h is_mesh_import_file).
bool is_mesh_file(const std::string& path);

/// Write `buf` to `file` with the writer for `target`'s extension; a missing
/// writer or a failed write is an error naming `target`. Channels are written
/// as `type` (TypeUnknown: the buffer's), except those `buf.spec().channelformats`
/// pins to a type other than TypeUnknown (an integer id channel stays float
/// in a half file).
bool write_image_file(const OIIO::ImageBuf& buf, const std::string& file, const std::string& target,
    OIIO::TypeDesc type, std::string* error);

/// A lat-long panorama is 2:1 (docs/design.md §1); anything else (a 1:1
/// "panorama", a photo) is an error naming `role` and the size. Every operator
/// that reads a panorama calls it (shrescale, glasstemplate env=, dropletrender's
/// environment).
bool check_latlong_panorama(
    const OIIO::ImageBuf& image, const std::string& role, std::string* error);

/// True when `a` and `b` have the same data window (origin and size) and the
/// same display window: two images of one photo's pixels.
bool same_data_and_display_windows(const OIIO::ImageSpec& a, const OIIO::ImageSpec& b);
/// An image's windows for messages: "WxH+X+Y (display WxH+X+Y)".
std::string windows_text(const OIIO::ImageSpec& spec);

/// True for the file extensions whose pixels are display-referred (png, jpg,
/// jpeg, gif, bmp, webp).
bool is_display_format(const std::string& path);

} // namespace dfx
