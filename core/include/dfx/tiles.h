// SPDX-License-Identifier: Apache-2.0
// Tiles of an image that merge exactly: a render split into horizontal bands
// (`tile=i/n`) and the paste that puts the bands back together.
//
// A tile is an image whose data window is its band and whose display (full)
// window is the whole image (OpenEXR's two windows; oiiotool --crop keeps the
// same meaning). paste_tiles() is oiiotool --paste at each tile's own origin,
// with two checks oiiotool does not make: where tiles overlap their pixels
// must be equal bit for bit, and together they must cover the display window.
#pragma once

#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

namespace dfx {

/// One tile of a split: `index` in [1, count].
struct TileSplit {
    int index = 0;
    int count = 0;
    bool defined() const { return count > 0; }
};

/// Parse "i/n" (1 <= i <= n <= 65536). False with a reason naming `text`
/// otherwise.
bool parse_tile(const std::string& text, TileSplit& tile, std::string* why);

/// The band of rows tile `tile` covers in the data window of `spec`: rows
/// [y + floor((i-1) H / n), y + floor(i H / n)) over the full width, all
/// channels. The n bands are disjoint and cover the data window; a band of an
/// image with fewer rows than tiles may be empty.
OIIO::ROI tile_roi(const OIIO::ImageSpec& spec, const TileSplit& tile);

/// The band an operator's `tile=` value names in the data window of `spec`:
/// parse_tile(text), then tile_roi(spec). An empty `text` is no split: `tile`
/// stays undefined and `roi` the undefined ROI (the whole image). False with
/// parse_tile's reason when `text` is not "i/n".
bool tile_band(const OIIO::ImageSpec& spec, const std::string& text, TileSplit& tile,
    OIIO::ROI& roi, std::string* why);

/// `src` restricted to the pixels of `roi` (data window = those, display
/// window, metadata and every channel kept). Pixels are copied exactly.
bool crop_to(OIIO::ImageBuf& dst, const OIIO::ImageBuf& src, OIIO::ROI roi);

/// Assemble `tiles` into `dst`: the display window of the first tile (all must
/// share it and the channel names), every tile's pixels at its data window,
/// the first tile's metadata. False with a reason when the windows or channels
/// differ, when two tiles disagree on a pixel they share, or when a pixel of the
/// display window is in no tile. `names` name the tiles in messages.
bool paste_tiles(OIIO::ImageBuf& dst, const std::vector<const OIIO::ImageBuf*>& tiles,
    const std::vector<std::string>& names, std::string* why);

} // namespace dfx
