// SPDX-License-Identifier: Apache-2.0
#include <dfx/tiles.h>

#include <cstring>

#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/strutil.h>

#include <dfx/param_table.h>

namespace dfx {

using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::ROI;
using OIIO::Strutil::fmt::format;

bool
parse_tile(const std::string& text, TileSplit& tile, std::string* why)
{
    constexpr long long max_tiles = 65536;
    const size_t slash = text.find('/');
    long long i = 0, n = 0;
    if (slash == std::string::npos || !param_text::parse_integer(text.substr(0, slash), i)
        || !param_text::parse_integer(text.substr(slash + 1), n) || n < 1 || n > max_tiles || i < 1
        || i > n) {
        if (why)
            *why = format("tile '{}' is not I/N with 1 <= I <= N <= {} (e.g. tile=1/4 is the "
                          "first of four bands)",
                text, max_tiles);
        return false;
    }
    tile.index = int(i);
    tile.count = int(n);
    return true;
}

ROI
tile_roi(const ImageSpec& spec, const TileSplit& tile)
{
    // 64-bit products: H * n stays exact for any image height.
    const long long H = spec.height;
    const int y0 = spec.y + int(H * (tile.index - 1) / tile.count);
    const int y1 = spec.y + int(H * tile.index / tile.count);
    return ROI(spec.x, spec.x + spec.width, y0, y1, spec.z, spec.z + std::max(1, spec.depth), 0,
        spec.nchannels);
}

bool
tile_band(
    const ImageSpec& spec, const std::string& text, TileSplit& tile, ROI& roi, std::string* why)
{
    tile = TileSplit();
    roi = ROI();
    if (text.empty())
        return true;
    if (!parse_tile(text, tile, why))
        return false;
    roi = tile_roi(spec, tile);
    return true;
}

bool
crop_to(ImageBuf& dst, const ImageBuf& src, ROI roi)
{
    roi.chbegin = 0, roi.chend = src.nchannels(); // every channel, whatever roi says
    ImageSpec spec = src.spec();
    spec.set_roi(roi); // data window only; the display window stays the image
    dst.reset(spec);
    return OIIO::ImageBufAlgo::copy(dst, src, OIIO::TypeUnknown, roi);
}

bool
paste_tiles(ImageBuf& dst, const std::vector<const ImageBuf*>& tiles,
    const std::vector<std::string>& names, std::string* why)
{
    auto fail = [&](const std::string& message) {
        if (why)
            *why = message;
        return false;
    };
    auto name = [&](size_t k) { return k < names.size() ? names[k] : format("tile {}", k + 1); };
    if (tiles.empty())
        return fail("no tiles to merge");
    const ImageSpec& first = tiles[0]->spec();
    const ROI full = first.roi_full();
    for (size_t k = 0; k < tiles.size(); ++k) {
        const ImageSpec& s = tiles[k]->spec();
        if (s.full_x != first.full_x || s.full_y != first.full_y || s.full_width != first.full_width
            || s.full_height != first.full_height)
            return fail(
                format("'{}' has the display window {}x{}{:+d}{:+d}, '{}' has {}x{}{:+d}{:+d}: "
                       "tiles of one image share it",
                    name(k), s.full_width, s.full_height, s.full_x, s.full_y, name(0),
                    first.full_width, first.full_height, first.full_x, first.full_y));
        if (s.channelnames != first.channelnames)
            return fail(format("'{}' has the channels {}, '{}' has {}", name(k),
                OIIO::Strutil::join(s.channelnames, ","), name(0),
                OIIO::Strutil::join(first.channelnames, ",")));
        if (s.depth > 1 || s.full_depth > 1)
            return fail("'" + name(k) + "' is a volume image; tiles are 2D");
        const ROI data = s.roi();
        if (data.xbegin < full.xbegin || data.xend > full.xend || data.ybegin < full.ybegin
            || data.yend > full.yend)
            return fail(format("'{}': its data window {}x{}{:+d}{:+d} reaches outside the display "
                               "window {}x{}{:+d}{:+d}",
                name(k), s.width, s.height, s.x, s.y, first.full_width, first.full_height,
                first.full_x, first.full_y));
    }

    // The merged image: the display window as its data window, float.
    const int W = full.width(), H = full.height(), nch = first.nchannels;
    ImageSpec spec = first;
    spec.set_format(OIIO::TypeFloat);
    spec.x = full.xbegin, spec.y = full.ybegin;
    spec.width = W, spec.height = H;
    spec.tile_width = spec.tile_height = spec.tile_depth = 0;
    std::vector<float> merged(size_t(W) * H * nch, 0.0f);
    std::vector<int> owner(size_t(W) * H, -1); // the first tile that gave each pixel
    std::vector<float> row;
    for (size_t k = 0; k < tiles.size(); ++k) {
        const ImageSpec& s = tiles[k]->spec();
        row.resize(size_t(s.width) * nch);
        for (int y = s.y; y < s.y + s.height; ++y) {
            const ROI line(s.x, s.x + s.width, y, y + 1, 0, 1, 0, nch);
            if (!tiles[k]->get_pixels(line, OIIO::TypeFloat, row.data()))
                return fail("'" + name(k) + "': " + tiles[k]->geterror());
            for (int x = s.x; x < s.x + s.width; ++x) {
                const size_t p = size_t(y - full.ybegin) * W + size_t(x - full.xbegin);
                float* out = &merged[p * nch];
                const float* in = &row[size_t(x - s.x) * nch];
                if (owner[p] < 0) {
                    std::memcpy(out, in, sizeof(float) * nch);
                    owner[p] = int(k);
                } else if (std::memcmp(out, in, sizeof(float) * nch) != 0) {
                    return fail(format("'{}' and '{}' overlap at pixel ({}, {}) with different "
                                       "values: they are not tiles of one render",
                        name(size_t(owner[p])), name(k), x, y));
                }
            }
        }
    }
    size_t missing = 0, first_missing = 0;
    for (size_t p = owner.size(); p-- > 0;)
        if (owner[p] < 0)
            ++missing, first_missing = p;
    if (missing)
        return fail(format("{} pixels of the {}x{} image are in none of the {} tiles, the first "
                           "at ({}, {}): a tile is missing",
            missing, W, H, tiles.size(), full.xbegin + int(first_missing % W),
            full.ybegin + int(first_missing / W)));
    dst.reset(spec);
    if (!dst.set_pixels(dst.roi(), OIIO::TypeFloat, merged.data()))
        return fail(dst.geterror());
    return true;
}

} // namespace dfx
