#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The README's main job: the whole droplet chain on the ladybird sample
# (samples/ladybird/, a sunlit grass stem) -> out/final.exr and out/final.png.
#
#   photo ─ proxy (cylinder along the stem, receding: samples/ladybird/ladybird_proxy.txt)
#         ─ dofestimate                          -> focus distance + lens radius on the stem
#   photo ─ proxy (plane at the blade's depth, samples/ladybird/ladybird_blade_proxy.txt)
#         ─ proxymask (the blade's outline)      -> the blade in the lower left
#   stem + blade ─ proxymerge                    -> one proxy of both (the stem's lens kept)
#         ─ strokesolve (material strokes, the sun direction read off the photo)
#                                                -> E_sun, L_env, albedo texture
#   photo ─ photoenv (the photo's surroundings: the frame, push-pull filled over the sphere)
#         ─ shrescale (luminance μ, to the solve's sky)  -> rescaled environment
#         ─ heightfield + resting (6 beads on the stem, 5 on the blade) + hanging (4 pendant drops, JSON) + smooth
#         ─ dropletrender (Embree, thin lens)    -> I, I_aug, I_naug, M
#         ─ diffcomp                             -> composite
#         ─ grain (the photo's noise on the changed pixels) -> final EXR + PNG preview
#
# It prints no warning: Algorithm 1 converges (≈ 300 iterations; the cap is raised
# to 400) and the lights it finds agree with the colour order (samples/ladybird/
# README.md "The solve"). samples/ladybird/README.md says how each input was made
# and why the sun is given (a cylinder constrains it only across its axis).
#
# DFXTOOL overrides the host (default: build/bin/dfxtool); extra arguments are
# passed to dfxtool before the chain (e.g. --threads 2 -v --runstats); DFX_DEMO_OUT
# overrides the output folder (default: out/). samples/run_demo.py is the same
# job from Python; samples/run_leaf.sh is the former main job (the backlit leaf).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${DFXTOOL:-$root/build/bin/dfxtool}"
out="${DFX_DEMO_OUT:-$root/out}"
mkdir -p "$out"
s="$root/samples"
l="$s/ladybird"
# shellcheck disable=SC2046
"$dfxtool" "$@" \
    "$l/ladybird.jpg" --label photo \
    $(cat "$l/ladybird_proxy.txt") --label stem \
    photo stem --dofestimate --label stemlens \
    photo $(cat "$l/ladybird_blade_proxy.txt") "$l/ladybird_blade_mask.png" --proxymask --label blade \
    stemlens blade --proxymerge --label proxy \
    photo proxy "$l/ladybird_materials.png" --strokesolve:$(cat "$l/ladybird_sun.txt"):max_iterations=400 --label solve \
    photo proxy --photoenv --label surroundings \
    proxy solve surroundings --shrescale:mu=luminance --label env \
    proxy "$l/ladybird_droplets.png" --heightfield --resting \
    proxy --hanging:max_tilt=30 "$l/ladybird_hanging.json" \
    --smooth:level=2 --label drops \
    photo proxy solve env drops --dropletrender --label coverage \
    --diffcomp photo --swap coverage --grain -o "$out/final.exr" -o "$out/final.png"
echo "demo: wrote $out/final.exr and $out/final.png"
