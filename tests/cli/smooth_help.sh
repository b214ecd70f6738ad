#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# Every geometry operator documents itself: --help-op prints the stack order
# and each declared modifier with its default.
#   bash tests/cli/smooth_help.sh path/to/dfxtool
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
fail() { echo "FAIL: $*"; exit 1; }
for spec in "heightfield:n aspect sigma profile threshold min_area max_area" \
            "resting:cell cells_per_radius max_vertices min_coverage contour_sigma preserve_volume lift" \
            "hanging:epsilon m n radius_scale min_coverage attach search max_tilt contact_angle capillary_length cap_rings" \
            "smooth:level scheme max_triangles"; do
    verb=${spec%%:*}
    out=$("$DFXTOOL" --help-op "$verb" 2>&1) || fail "--help-op $verb"
    echo "$out" | grep -q "Stack:" || fail "$verb: no stack order"
    for p in ${spec#*:}; do
        echo "$out" | grep -qE "^ +$p " || fail "$verb: modifier $p not listed"
    done
done
echo ok
