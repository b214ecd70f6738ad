#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: SHRescale from files. Inputs are built with oiiotool (an independent tool):
# a proxy of a sphere from dfxtool, a SOLVE image with stroke.mask = 1 and
# dfx:Lenv = (0.2, 0.3, 0.4), and a constant panorama of radiance 2. Oracle:
# E' = 2π on every normal and C_p = π, so μ = L_env / 2 = (0.1, 0.15, 0.2)
# exactly (checked to 1e-5). Then the bad-input cases: a panorama that is not
# 2:1, and a solve without dfx:Lenv, each a clear error with no output file.
set -eu
DFX="$1"
SRC="${DFX_SOURCE_DIR:?}"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

oiiotool --pattern constant:color=0.5,0.5,0.5 64x40 3 -o "$T/photo.exr"
"$DFX" "$T/photo.exr" --proxy:shape=sphere:radius=30:hfov=40 -o "$T/proxy.exr"
oiiotool --pattern constant:color=0.3,0.3,0.3,0,1 64x40 5 \
    --chnames albedo.R,albedo.G,albedo.B,specular.k,stroke.mask \
    --attrib:type=float[3] dfx:Lenv "0.2,0.3,0.4" --attrib dfx:Cmodel hemisphere \
    -d float -o "$T/solve.exr"
oiiotool --pattern constant:color=2,2,2 64x32 3 -d float -o "$T/pano.exr"

"$DFX" "$T/proxy.exr" "$T/solve.exr" "$T/pano.exr" --shrescale -o "$T/out.exr" 2>"$T/log"
mu=$(iinfo -v "$T/out.exr" | sed -n 's/^ *dfx:mu: //p')
[ -n "$mu" ] || { echo "no dfx:mu"; iinfo -v "$T/out.exr"; exit 1; }
iinfo -v "$T/out.exr" | grep -q 'dfx:sh9' || { echo "no dfx:sh9"; exit 1; }
/usr/bin/python3 - "$mu" <<'PY'
import sys
mu = [float(v) for v in sys.argv[1].replace(',', ' ').split()]
want = [0.1, 0.15, 0.2]
assert len(mu) == 3 and all(abs(a - b) <= 1e-5 * b for a, b in zip(mu, want)), (mu, want)
PY
# The output is the panorama x mu: 2 * mu = L_env everywhere.
oiiotool "$T/out.exr" --printstats | grep -q 'Stats Avg: 0.200000 0.300000 0.400000' \
    || { oiiotool "$T/out.exr" --printstats; exit 1; }

oiiotool --pattern constant:color=1,1,1 50x50 3 -d float -o "$T/square.exr"
if "$DFX" "$T/proxy.exr" "$T/solve.exr" "$T/square.exr" --shrescale -o "$T/bad.exr" 2>"$T/err"; then
    echo "a 50x50 panorama was accepted"; exit 1
fi
grep -q 'ERROR: --shrescale' "$T/err" && grep -q 'not a 2:1' "$T/err" || { cat "$T/err"; exit 1; }
oiiotool "$T/solve.exr" --eraseattrib dfx:Lenv -o "$T/solve_nolenv.exr"
if "$DFX" "$T/proxy.exr" "$T/solve_nolenv.exr" "$T/pano.exr" --shrescale -o "$T/bad.exr" 2>"$T/err"; then
    echo "a solve without dfx:Lenv was accepted"; exit 1
fi
grep -q 'dfx:Lenv' "$T/err" || { cat "$T/err"; exit 1; }
[ ! -e "$T/bad.exr" ] || { echo "partial output left behind"; exit 1; }
echo "shrescale_cli: ok"
