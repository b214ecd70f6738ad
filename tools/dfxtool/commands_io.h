// SPDX-License-Identifier: Apache-2.0
// The oiiotool commands dfxtool shares for getting images in and out of a
// pipeline: --ch, --attrib, --info. Each works on one stack item and reports
// errors as values; the stack machine (dfxtool.cpp) only wires them in.
#pragma once

#include <string>

#include <dfx/color.h>
#include <dfx/operator.h>

namespace dfx::tool {

/// oiiotool's --ch CHANLIST: a comma-separated list of channels of `src`, by
/// name or index, renamed with `new=old`, or constants `new=0.5` / `=0.5`
/// (a constant without a name is called "channelN"). The result keeps the
/// windows and metadata of `src` (ImageBufAlgo::channels).
bool shuffle_channels(const OIIO::ImageBuf& src, const std::string& chanlist, OIIO::ImageBuf& dst,
    std::string* error);

/// oiiotool's --attrib NAME VALUE with `type` ("" = inferred as oiiotool
/// does: comma-separated integers are int, numbers float, else string;
/// or int, float, string, double, and arrays such as float[8]).
bool set_attribute(OIIO::ImageSpec& spec, const std::string& name, const std::string& value,
    const std::string& type, std::string* error);

/// True for the attributes that record a colour space (colorInteropID,
/// dfx:ColorSpace, oiio:ColorSpace, chromaticities): setting one with
/// --attrib re-tags the item instead of being overwritten on write.
bool is_colour_tag(const std::string& name);

/// oiiotool's --info text for an item read from `name`: "name : W x H, N
/// channel, float openexr" and, when `verbose`, the channel list, tiles,
/// windows (when not the default) and every attribute.
std::string describe_info(const Item& item, const std::string& name, bool verbose);

} // namespace dfx::tool
