// SPDX-License-Identifier: Apache-2.0
// dfxtool: an oiiotool-style stack machine over DropletFX operators.
//
// Arguments are read left to right. A bare name (or -i NAME) pushes an image
// — or, if NAME is a --label, the labelled item again. Commands pop their
// inputs and push their results; -o writes the top without popping. Modifiers
// ride on the command: --verb:name=value:other='quoted:value'.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <dfx/color.h>
#include <dfx/image_io.h>
#include <dfx/operator.h>
#include <dfx/registry.h>

namespace dfx::tool {

/// One command-line argument split into the command and its modifiers.
struct ParsedArg {
    std::string command; ///< with dashes stripped to one leading '-' form removed: "o", "diffcomp"
    std::vector<std::pair<std::string, std::string>> modifiers;
    bool is_option = false; ///< started with '-' (and is not a negative number)
    std::string error; ///< non-empty when the argument is malformed (an unterminated quote)
};

/// Split "--cmd:a=1:b='x:y'" into {cmd, {{a,1},{b,x:y}}}. Quotes (' or ")
/// protect ':' inside values and are removed.
ParsedArg parse_arg(const std::string& arg);

/// Expand a frame range "1-10", "1-10x2", "10-1", "1,3,5-7".
bool parse_frame_range(const std::string& text, std::vector<int>& frames, std::string* error);
/// Replace '#' (4 digits), '@' (1 digit) runs and printf "%0Nd" with `frame`.
std::string substitute_frame(const std::string& text, int frame, bool* changed = nullptr);

/// Run dfxtool with the given arguments (argv[0] excluded). Returns the exit code.
int run(const std::vector<std::string>& args);

} // namespace dfx::tool
