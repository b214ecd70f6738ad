// SPDX-License-Identifier: Apache-2.0
// No silent NaN (docs/design.md §14): the scans every operator's inputs go
// through and every result is checked with. A NaN or an infinity in an input
// image is an error naming the input, the count and the first pixel; one in
// a result (an image or a mesh) is an error too: it would be written to a
// file without a word otherwise.
//
//   dfxtool scans every image input of every operator before it runs and every
//   output after; the C++ forms call require_finite() on their own inputs.
#pragma once

#include <cstddef>
#include <string>

#include <OpenImageIO/imagebuf.h>

#include <dfx/mesh.h>

namespace dfx {

class Result;

/// What a scan found: how many values are NaN or infinite, and the first one
/// in scan order (rows top to bottom, then pixels, then channels).
struct NonFiniteCount {
    size_t nan = 0, inf = 0;
    int x = 0, y = 0, channel = 0; ///< the first one (image: pixel and channel)
    size_t count() const { return nan + inf; }
    explicit operator bool() const { return count() > 0; }
};

/// Scan the pixels of `image` inside `roi` (default: all of it). Any pixel
/// type; deterministic for any thread count.
NonFiniteCount find_non_finite(const OIIO::ImageBuf& image, OIIO::ROI roi = {}, int nthreads = 0);
/// Scan vertex positions and normals; `x` is the mesh index, `y` the vertex,
/// `channel` 0–2 a position coordinate and 3–5 a normal one.
NonFiniteCount find_non_finite(const MeshList& meshes);

/// "3 NaN and 1 infinite values (first at pixel (4, 7), channel 'A')".
std::string describe_non_finite(const NonFiniteCount& found, const OIIO::ImageBuf& image);
/// "2 NaN values in vertex positions (first in mesh 0 'hanging_0', vertex 12)".
std::string describe_non_finite(const NonFiniteCount& found, const MeshList& meshes);

/// For a working form: when `image` (called `role` in the message, e.g.
/// "input 'M'") holds a NaN or an infinity, record the error on `out` and
/// return false.
bool require_finite(
    Result& out, const OIIO::ImageBuf& image, const std::string& role, int nthreads = 0);
/// The same for operators whose errors ride on their destination ImageBuf.
bool require_finite(
    OIIO::ImageBuf& dst, const OIIO::ImageBuf& image, const std::string& role, int nthreads = 0);

} // namespace dfx
