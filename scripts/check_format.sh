#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Every C++ file of the repository must be clang-format clean (the committed
# .clang-format, clang-format 14). Run by ctest as the test `format`, hence by
# `bash scripts/dfx.sh test` and .ci/run.
#
#   bash scripts/check_format.sh          list the files that are not clean, exit 1 if any
#   bash scripts/check_format.sh --fix    format them in place
#
# Exit 77 (ctest: skipped) when clang-format 14 is not installed.
set -euo pipefail
cd "$(dirname "$0")/.."

formatter="${CLANG_FORMAT:-}"
if [ -z "$formatter" ]; then
    for candidate in clang-format-14 clang-format; do
        if command -v "$candidate" > /dev/null &&
           "$candidate" --version | grep -q "version 14\."; then
            formatter="$candidate"
            break
        fi
    done
fi
if [ -z "$formatter" ]; then
    echo "check_format: clang-format 14 is not installed (apt-get install clang-format-14);" \
         "the format check is skipped" >&2
    exit 77
fi

if git rev-parse --is-inside-work-tree > /dev/null 2>&1; then
    mapfile -t files < <(git ls-files '*.cpp' '*.h')
else
    mapfile -t files < <(find core plugins tools tests bench -name '*.cpp' -o -name '*.h' | sort)
fi

bad=0
checked=0
for f in "${files[@]}"; do
    checked=$((checked + 1))
    if [ "${1:-}" = "--fix" ]; then
        "$formatter" -i "$f"
    elif ! "$formatter" --dry-run -Werror "$f" > /dev/null 2>&1; then
        echo "not clang-format clean: $f (bash scripts/check_format.sh --fix)"
        bad=$((bad + 1))
    fi
done
echo "check_format: $checked files checked with $formatter, $bad not clean"
[ "$bad" -eq 0 ]
