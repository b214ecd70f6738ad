#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The second example (the README's main job until issue 12): the backlit leaf of
# samples/photo/ with default parameters -> out/leaf/final.exr and out/leaf/final.png.
#
# Its limits, and the warnings it prints on purpose: the leaf is lit from behind
# (light through the blade), which the reflectance model of --strokesolve does not
# describe, and the single cylinder constrains the sun only across its axis, so
# sun=auto warns that the sun direction is poorly constrained (~69 deg) and Algorithm 1
# stops at its iteration cap (warned); the CC0 sunset panorama has a few negative
# texels from its DWAB compression, which --shrescale clamps with a warning. The
# proxy's depth is one plane, so --dofestimate cannot be used here (it says focus and
# aperture cannot be told apart); samples/run_demo.sh (the ladybird) has neither problem.
#
#   photo ─ proxy (cylinder, samples/photo/leaf_proxy.txt)
#         ─ strokesolve (material strokes)       -> E_sun, L_env, albedo texture
#         ─ shrescale (CC0 sunset panorama)      -> rescaled environment
#         ─ heightfield + resting (droplet strokes) + hanging (JSON list) + smooth
#         ─ dropletrender (Embree)               -> I, I_aug, I_naug, M
#         ─ diffcomp                             -> final EXR + PNG preview
#
# DFXTOOL overrides the host (default: build/bin/dfxtool); extra arguments are
# passed to dfxtool before the chain (e.g. --threads 2 -v --runstats); DFX_DEMO_OUT
# overrides the output folder (default: out/leaf/).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${DFXTOOL:-$root/build/bin/dfxtool}"
out="${DFX_DEMO_OUT:-$root/out/leaf}"
mkdir -p "$out"
s="$root/samples"
# shellcheck disable=SC2046
"$dfxtool" "$@" \
    "$s/photo/leaf.jpg" --label photo \
    $(cat "$s/photo/leaf_proxy.txt") --label proxy \
    photo proxy "$s/photo/leaf_materials.png" --strokesolve --label solve \
    proxy solve "$s/panoramas/sunset.exr" --shrescale --label env \
    proxy "$s/photo/leaf_droplets.png" --heightfield --resting \
    proxy --hanging "$s/photo/leaf_hanging.json" \
    --smooth:level=2 --label drops \
    photo proxy solve env drops --dropletrender \
    --diffcomp -o "$out/final.exr" -o "$out/final.png"
echo "leaf: wrote $out/final.exr and $out/final.png"
