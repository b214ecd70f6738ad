// SPDX-License-Identifier: Apache-2.0
// Image bytes -> the host's read path (regular file, header budget, OIIO read,
// truncation) -> the operators' input checks: proxy layout, the NaN scan,
// the lat-long check and the differential composite's checks.
// The first byte picks the extension the bytes are read as.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include <OpenImageIO/imagebuf.h>

#include <dfx/budget.h>
#include <dfx/color.h>
#include <dfx/finite.h>
#include <dfx/image_io.h>
#include <dfx/proxy_surface.h>

#include "differential_composite.h"
#include "fuzz_file.h"

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    static std::unique_ptr<dfx::ColorContext> color = [] {
        // A small budget (1 MiB): the header check refuses what it must refuse all
        // the same, and what is read stays small enough to decode quickly
        // (an 8-bit PNG of 65 kB may declare 256 MB of pixels). Most of the time
        // per input goes to pixels (the buffers' page faults, the NaN scans), so
        // a smaller budget buys executions, not lost code paths.
        dfx::set_memory_budget(std::uint64_t(1) << 20, "fuzzing");
        std::string why;
        return dfx::ColorContext::create("", &why);
    }();
    if (!color)
        return 0;
    static const char* const exts[]
        = { ".exr", ".png", ".jpg", ".tif", ".hdr", ".bmp", ".tga", ".ppm" };
    const dfx_fuzz::InputFile file("dfx_fuzz_image", exts, data, size);
    if (!file.ok())
        return 0;
    dfx::Item item;
    std::string why;
    if (dfx::read_item(file.path(), *color, "", item, &why) && dfx::ensure_float_data(item, &why)) {
        const OIIO::ImageBuf& image = *item.image;
        (void)dfx::find_non_finite(image, {}, 1);
        (void)dfx::check_latlong_panorama(image, "fuzz", &why);
        dfx::ProxySurface proxy;
        (void)proxy.init(image, &why);
        OIIO::ImageBuf out;
        (void)dfx::differential_composite(out, image, image, image, image, {}, {}, 1);
    }
    return 0;
}
