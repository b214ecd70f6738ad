#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The README's main job on the bundled samples: writes out/final.exr and out/final.png.
# (Placeholder until DropletRender lands: a DifferentialComposite chain where the
# "render" is a brightened disc made with oiiotool.)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${DFXTOOL:-$root/build/bin/dfxtool}"
out="$root/out"; mkdir -p "$out"
photo="$root/samples/photo/leaf.jpg"
export OCIO="${OCIO:-$root/ocio_configs/dfx/config.ocio}"
w=$(oiiotool --info "$photo" | awk '{print $3}'); h=$(oiiotool --info "$photo" | awk '{print $5}' | tr -d ',')
oiiotool --colorconfig "$OCIO" "$photo" --colorconvert sRGB lin_rec709 -d float -o "$out/naug.exr"
oiiotool --pattern constant:color=0 "${w}x${h}" 1 --fill:color=1 100x100+900+550 --blur 9x9 -d float -o "$out/mask.exr"
oiiotool "$out/naug.exr" --mulc 1.6 -d float -o "$out/aug.exr"
"$dfxtool" "$photo" "$out/aug.exr" "$out/naug.exr" "$out/mask.exr" --diffcomp \
  -o "$out/final.exr" -o "$out/final.png"
echo "demo: wrote $out/final.exr and $out/final.png"
