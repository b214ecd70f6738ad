// SPDX-License-Identifier: Apache-2.0
// Metadata parsing: dfx: attributes given as strings of numbers, float arrays
// of any length and single values, as a file could carry them.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

#include <dfx/metadata.h>

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    OIIO::ImageSpec spec(4, 4, 3, OIIO::TypeFloat);
    const std::string text(reinterpret_cast<const char*>(data), size);
    spec.attribute("dfx:Esun", text);
    std::vector<float> floats(size / sizeof(float));
    if (!floats.empty())
        std::memcpy(floats.data(), data, floats.size() * sizeof(float));
    spec.attribute(
        "dfx:sh9", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, int(floats.size())), floats.data());
    if (size >= 4) {
        float one = 0;
        std::memcpy(&one, data, 4);
        spec.attribute("dfx:hfov", one);
    }
    std::vector<float> values;
    for (size_t count : { size_t(0), size_t(3), size_t(9) }) {
        if (dfx::get_float_array(spec, "dfx:Esun", values, count) && count
            && values.size() != count)
            __builtin_trap();
        (void)dfx::get_float_array(spec, "dfx:sh9", values, count);
        (void)dfx::get_float_array(spec, "dfx:hfov", values, count);
    }
    OIIO::ImageSpec copy;
    dfx::copy_dfx_metadata(copy, spec);
    return 0;
}
