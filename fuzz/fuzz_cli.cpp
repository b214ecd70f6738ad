// SPDX-License-Identifier: Apache-2.0
// The command-line grammar: argument splitting and quoting, frame ranges and
// patterns, memory sizes, checked integers and every parameter type's parser.
// Invariants: no crash, no UB, a parsed frame list is what its pieces say.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Imath/ImathVec.h>

#include <dfx/budget.h>
#include <dfx/operator.h>
#include <dfx/param_table.h>

#include "dfxtool.h"

extern "C" int
LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    const std::string text(reinterpret_cast<const char*>(data), size);
    const dfx::tool::ParsedArg parsed = dfx::tool::parse_arg(text);
    (void)parsed;
    std::vector<int> frames;
    std::string why;
    if (dfx::tool::parse_frame_range(text, frames, &why)) {
        if (frames.empty() || frames.size() > 1000000)
            __builtin_trap();
        (void)dfx::tool::substitute_frame(text, frames.front());
    }
    std::uint64_t bytes = 0;
    if (dfx::parse_memory_size(text, bytes) && bytes > (std::uint64_t(1) << 62))
        __builtin_trap();
    long long i = 0;
    (void)dfx::param_text::parse_integer(text, i);
    int iv = 0;
    (void)dfx::ParamCodec<int>::parse(text, iv);
    unsigned u = 0;
    (void)dfx::ParamCodec<unsigned>::parse(text, u);
    double d = 0;
    (void)dfx::ParamCodec<double>::parse(text, d);
    Imath::V3f v;
    (void)dfx::ParamCodec<Imath::V3f>::parse(text, v);
    // Modifiers checked against a declaration, as the host does.
    dfx::OpDecl decl;
    decl.params = { { "n", dfx::ParamType::Int, "4", "n", 1, 64 },
        { "g", dfx::ParamType::Float, "0.5", "g", 0, 2 },
        { "l", dfx::ParamType::FloatList, "1,2,3", "l", 0, 10, {}, 3 } };
    dfx::Params params(&decl);
    for (const auto& [key, value] : parsed.modifiers)
        if (decl.find_param(key))
            (void)params.set(key, value, &why);
    (void)params.get_int("n");
    return 0;
}
