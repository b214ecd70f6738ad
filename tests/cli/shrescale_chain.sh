#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: the issue's chain photo -> proxy -> strokesolve -> shrescale in ONE dfxtool
# command, on the sample leaf reduced 4x (oiiotool; strokes resampled without
# filtering so labels survive) with the sample proxy parameters scaled by 1/4.
# Checks that metadata flows along: the rescaled panorama carries a finite positive
# dfx:mu, dfx:sh9 (27 values) and the solve's dfx:Esun / dfx:sundir, and that it is
# the input panorama's size. (The numbers themselves are tested in tests/shrescale.)
set -eu
DFX="$1"
SRC="${DFX_SOURCE_DIR:?}"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

oiiotool "$SRC/samples/photo/leaf.jpg" --resize 480x300 -o "$T/leaf.png"
oiiotool "$SRC/samples/photo/leaf_materials.png" --resample:interp=0 480x300 \
    --attrib oiio:ColorSpace sRGB -o "$T/materials.png"
"$DFX" "$T/leaf.png" --label photo \
    --proxy:shape=cylinder:hfov=11.85:depth=0.5:p0=50,426.25:p1=412.5,-126.25:radius=325 --label proxy \
    photo proxy "$T/materials.png" --strokesolve --label solve \
    proxy solve "$SRC/samples/panoramas/sunset.exr" --shrescale -o "$T/rescaled.exr" 2>"$T/log" \
    || { cat "$T/log"; exit 1; }
info=$(iinfo -v "$T/rescaled.exr")
grep -q '1024 x  512' <<<"$info" || { echo "$info"; exit 1; }
for key in dfx:mu dfx:sh9 dfx:Esun dfx:sundir dfx:Lenv; do
    grep -q "$key" <<<"$info" || { echo "missing $key"; echo "$info"; exit 1; }
done
mu=$(sed -n 's/^ *dfx:mu: //p' <<<"$info")
/usr/bin/python3 - "$mu" <<'PY'
import math, sys
mu = [float(v) for v in sys.argv[1].replace(',', ' ').split()]
assert len(mu) == 3 and all(math.isfinite(m) and m > 0 for m in mu), mu
PY
stats=$(oiiotool "$T/rescaled.exr" --printstats)
grep -q 'NanCount: 0 0 0' <<<"$stats" && grep -q 'InfCount: 0 0 0' <<<"$stats" \
    || { echo "$stats"; exit 1; }
echo "shrescale_chain: ok (mu = $mu)"
