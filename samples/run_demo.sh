#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The README's main job: the whole droplet chain on the bundled samples with
# default parameters -> out/final.exr and out/final.png.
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
# overrides the output folder (default: out/). samples/run_demo.py is the same
# job from Python.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${DFXTOOL:-$root/build/bin/dfxtool}"
out="${DFX_DEMO_OUT:-$root/out}"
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
echo "demo: wrote $out/final.exr and $out/final.png"
