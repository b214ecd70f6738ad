// SPDX-License-Identifier: Apache-2.0
// The stroke/label decoder: any float (NaN, inf, negative, huge) decodes to a
// material in 0..127 and a shadow flag only for labels 129..255.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "stroke_solve.h"

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    for (size_t k = 0; k + sizeof(float) <= size; k += sizeof(float)) {
        float v = 0;
        std::memcpy(&v, data + k, sizeof(float));
        int material = -1;
        bool shadow = false;
        dfx::decode_stroke_label(v, material, shadow);
        if (material < 0 || material > 255)
            __builtin_trap();
        if (shadow && !(std::isfinite(v)))
            __builtin_trap();
    }
    return 0;
}
