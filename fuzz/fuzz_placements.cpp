// SPDX-License-Identifier: Apache-2.0
// The placements reader (--hanging): the bytes as inline text, as a .csv and
// as a .json file. Every accepted placement passes the checks it promises.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "hanging_droplets.h"

namespace {
std::string
write_temp(const uint8_t* data, size_t size, const char* ext)
{
    const std::string path = "/tmp/dfx_fuzz_placements_" + std::to_string(getpid()) + ext;
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f)
        return "";
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    return path;
}

void
check(const std::vector<dfx::HangingPlacement>& placements)
{
    for (const dfx::HangingPlacement& p : placements)
        if (!std::isfinite(p.x) || !std::isfinite(p.y) || !(p.radius > 0)
            || p.radius > dfx::k_max_hanging_radius_px || p.epsilon < 1 || p.epsilon > 2
            || p.slices < 3 || p.slices > 1024 || p.levels < 1 || p.levels > 1024)
            __builtin_trap();
}
} // namespace

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string text(reinterpret_cast<const char*>(data), size);
    const dfx::HangingPlacement defaults;
    std::vector<dfx::HangingPlacement> placements;
    std::string why;
    // Inline text (a name that is no file and does not look like one).
    if (text.find('/') == std::string::npos && text.find(".csv") == std::string::npos
        && text.find(".json") == std::string::npos && text.find('\0') == std::string::npos) {
        if (dfx::read_hanging_placements(text, defaults, placements, &why))
            check(placements);
    }
    for (const char* ext : { ".csv", ".json" }) {
        const std::string path = write_temp(data, size, ext);
        if (path.empty())
            continue;
        if (dfx::read_hanging_placements(path, defaults, placements, &why))
            check(placements);
        std::remove(path.c_str());
    }
    return 0;
}
