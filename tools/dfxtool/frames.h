// SPDX-License-Identifier: Apache-2.0
// Sequences of runs: frame patterns in arguments and manifests of photo sets.
//
// A frame run substitutes its number into every argument ('#', '@', '%04d',
// '{FRAME_NUMBER}', '{FRAME_NUMBER_PAD}'; substitute_frame in dfxtool.h). A
// manifest run substitutes one row of a CSV or JSON table: '{column}' becomes
// that row's value, and the row number (1-based) is its frame number.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace dfx::tool {

/// A table of runs: column names and one value per column per row.
struct Manifest {
    std::string path;
    std::vector<std::string> columns;
    std::vector<std::map<std::string, std::string>> rows;
};

/// Read a manifest: `.json` is an array of objects whose values are strings,
/// numbers or booleans (true = 1); anything else is CSV with a header row
/// (RFC 4180 quotes). Every row must give every column (JSON: the union of the
/// keys). False with a reason naming the file, the row and the column.
bool read_manifest(const std::string& path, Manifest& manifest, std::string* why);

/// The rows a manifest run takes: `frames` (row numbers, from --frames) when
/// `selected`, each in [1, rows]; else every row, 1 to rows.
bool select_manifest_rows(
    const Manifest& manifest, bool selected, std::vector<int>& frames, std::string* why);

/// Replace each '{name}' of `text` that names a column with `row`'s value.
/// '{FRAME_NUMBER}' and '{FRAME_NUMBER_PAD}' are left for substitute_frame; any
/// other '{identifier}' is an error ("the manifest has no column 'x'").
bool substitute_fields(const std::string& text, const Manifest& manifest, size_t row,
    std::string& out, std::string* why);

/// The arguments of one run of a sequence: each argument with the manifest row
/// (when `manifest` is given) and then the frame number substituted.
bool expand_arguments(const std::vector<std::string>& args, int frame, const Manifest* manifest,
    std::vector<std::string>& out, std::string* why);

} // namespace dfx::tool
