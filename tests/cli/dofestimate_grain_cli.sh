#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: --dofestimate and --grain from files, in the stack order the chain uses.
# Inputs are made with oiiotool (an independent tool). Oracles:
#  1. --dofestimate with focus= and aperture= given writes exactly those values
#     as dfx:focus_distance / dfx:lens_aperture on the proxy (read back by iinfo);
#     on a plane facing the camera (one depth) it warns and writes none.
#  2. --grain: the pixels outside the changed square are bit-identical to the
#     final (oiiotool --diff on the outside), the square changes, the model is in
#     dfx:grain_a/b/rho, and --threads 1 / 2 give identical files.
#  3. Bad input: a missing input is a clear error naming it, no output file.
set -eu
DFX="$1"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

# A textured photo (checker) and a plane proxy facing the camera.
oiiotool --pattern checker:width=16:height=16:color1=0.2,0.2,0.2:color2=0.6,0.6,0.6 160x120 3 \
    -d float -o "$T/photo.exr"
"$DFX" "$T/photo.exr" --proxy:shape=plane:hfov=40 -o "$T/proxy.exr"

"$DFX" "$T/photo.exr" "$T/proxy.exr" --dofestimate:focus=2.5:aperture=0.01 -o "$T/lens.exr"
info=$(iinfo -v "$T/lens.exr")
grep -q 'dfx:focus_distance: 2.5$' <<<"$info" || { echo "focus not written"; echo "$info"; exit 1; }
grep -q 'dfx:lens_aperture: 0.01$' <<<"$info" || { echo "aperture not written"; echo "$info"; exit 1; }

"$DFX" "$T/photo.exr" "$T/proxy.exr" --dofestimate -o "$T/nolens.exr" 2>"$T/log"
grep -q 'WARNING.*no lens metadata' "$T/log" || { echo "no warning"; cat "$T/log"; exit 1; }
if iinfo -v "$T/nolens.exr" | grep -q 'dfx:lens_aperture'; then
    echo "lens metadata written on one depth"; exit 1
fi

# Grain: a noisy photo, a final with a flat 40x40 square, M = 1 on the square.
oiiotool --pattern constant:color=0.4,0.4,0.4 160x120 3 --pattern noise:type=gaussian:mean=0:stddev=0.02:seed=3 160x120 3 \
    --add -d float -o "$T/noisy.exr"
oiiotool "$T/noisy.exr" --fill:color=0.5,0.5,0.5 40x40+60+40 -d float -o "$T/final.exr"
oiiotool --pattern constant:color=0 160x120 1 --fill:color=1 40x40+60+40 -d float -o "$T/M.exr"
"$DFX" --threads 1 "$T/noisy.exr" "$T/final.exr" "$T/M.exr" --grain:seed=5 -o "$T/g1.exr"
"$DFX" --threads 2 "$T/noisy.exr" "$T/final.exr" "$T/M.exr" --grain:seed=5 -o "$T/g2.exr"
cmp -s "$T/g1.exr" "$T/g2.exr" || oiiotool "$T/g1.exr" "$T/g2.exr" --diff --fail 0 >/dev/null \
    || { echo "thread counts differ"; exit 1; }
iinfo -v "$T/g1.exr" | grep -q 'dfx:grain_a' || { echo "no dfx:grain_a"; exit 1; }
iinfo -v "$T/g1.exr" | grep -q 'dfx:grain_rho' || { echo "no dfx:grain_rho"; exit 1; }
# Outside the square: identical (the square blanked in both before comparing).
oiiotool "$T/g1.exr" --fill:color=0,0,0 40x40+60+40 -o "$T/o1.exr"
oiiotool "$T/final.exr" --fill:color=0,0,0 40x40+60+40 -o "$T/o2.exr"
oiiotool "$T/o1.exr" "$T/o2.exr" --diff --fail 0 --failpercent 0 >/dev/null \
    || { echo "unchanged pixels changed"; exit 1; }
# Inside: grain of about the photo's sigma (0.02): the square's stddev.
sd=$(oiiotool "$T/g1.exr" --crop 40x40+60+40 --printstats | sed -n 's/.*Stats StdDev: \([0-9.]*\).*/\1/p' | head -1)
/usr/bin/python3 -c "import sys; s=float('$sd'); sys.exit(0 if 0.016 < s < 0.024 else 1)" \
    || { echo "grain stddev $sd, wanted about 0.02"; exit 1; }

if "$DFX" "$T/noisy.exr" "$T/final.exr" --grain -o "$T/bad.exr" 2>"$T/err"; then
    echo "grain without M accepted"; exit 1
fi
grep -q 'ERROR: --grain' "$T/err" || { cat "$T/err"; exit 1; }
[ ! -e "$T/bad.exr" ] || { echo "partial output left behind"; exit 1; }
echo "dofestimate_grain_cli: ok"
