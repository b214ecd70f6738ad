#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The realism reference (issue 12): synthetic droplets beside real ones on the leaf of
# samples/raindrops/raindrops.jpg, then scripts/realism_stats.py compares them.
#
#   photo ─ proxy (plane tilted 30° to the leaf, samples/raindrops/raindrops_proxy.txt)
#         ─ strokesolve (leaf strokes; the sun given; sun_fraction=0.1: an overcast photo)
#         ─ shrescale (CC0 city panorama: a bright overcast sky)
#         ─ heightfield + resting (6 droplets, sizes of 6 real ones) + smooth
#         ─ dropletrender ─ diffcomp -> DIR/final.exr, DIR/final.png
#         ─ realism_stats.py -> DIR/realism.md (the table), DIR/tiles.jpg (real above, ours below)
#
# Expected warnings (this is a reference, not the main job): a plane has one normal and
# the leaf has no cast shadow, so --strokesolve says sun and sky are not separable and
# uses the sun_fraction prior; Algorithm 1 stops at its iteration cap; city.exr has a few
# negative DWAB texels that --shrescale clamps.
#
# DFXTOOL overrides the host; extra arguments go to dfxtool; DFX_DEMO_OUT overrides the
# output folder (default: out/raindrops/).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${DFXTOOL:-$root/build/bin/dfxtool}"
out="${DFX_DEMO_OUT:-$root/out/raindrops}"
mkdir -p "$out"
s="$root/samples"
r="$s/raindrops"
# shellcheck disable=SC2046
"$dfxtool" "$@" \
    "$r/raindrops.jpg" --label photo \
    $(cat "$r/raindrops_proxy.txt") --label proxy \
    photo proxy "$r/raindrops_materials.png" --strokesolve:sundir=-0.4,0.8,0.45:sun_fraction=0.1 \
    --label solve \
    proxy solve "$s/panoramas/city.exr" --shrescale --label env \
    proxy "$r/raindrops_droplets.png" --heightfield --resting \
    --smooth:level=2 --label drops \
    photo proxy solve env drops --dropletrender \
    --diffcomp -o "$out/final.exr" -o "$out/final.png"
/usr/bin/python3 "$root/scripts/realism_stats.py" "$r/raindrops.jpg" "$out/final.png" \
    "$r/droplets.json" --tiles "$out/tiles.jpg" | tee "$out/realism.md"
echo "raindrops: wrote $out/final.exr, $out/final.png, $out/realism.md and $out/tiles.jpg"
