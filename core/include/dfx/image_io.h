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

struct WriteOptions {
    std::string datatype; ///< "", "half", "float", "uint8", "uint16"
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

/// True for the file extensions whose pixels are display-referred (png, jpg,
/// jpeg, gif, bmp, webp).
bool is_display_format(const std::string& path);

} // namespace dfx
