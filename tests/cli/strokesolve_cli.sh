#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# --strokesolve through dfxtool: stack order photo proxy strokes, metadata out, the
# bad-input errors and warnings on the command line. Inputs are made with oiiotool:
# a plane facing the camera (N = +Z, P = (0,0,-5), A = 1), strokes of material 1, the
# top half labelled "material 1 in shadow" (129), and a photo made with eq. 1 for
# E_sun = (3, 2.6, 2.2), L_env = (0.2, 0.26, 0.34), albedo (0.3, 0.5, 0.2), sun
# (0, 0.6, 0.8): lit I = a/pi (E 0.8 + pi L), shadow I = a L (values below).
# Oracle: those numbers; with gauge=region and the true albedo they come back.
set -u
DFXTOOL=${1:?usage: strokesolve_cli.sh path/to/dfxtool}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

oiiotool --pattern constant:color=0,0,1,0,0,-5,1 64x48 7 --chnames N.X,N.Y,N.Z,P.X,P.Y,P.Z,A \
    -d float -o "$T/proxy.exr" || fail "oiiotool proxy"
oiiotool --pattern constant:color=0.2891815,0.4610386,0.1800397 64x48 3 \
    --fill:color=0.06,0.13,0.068 64x24+0+0 -d float -o "$T/photo.exr" || fail "oiiotool photo"
oiiotool --pattern constant:color=0.00392157 64x48 1 --fill:color=0.505882 64x24+0+0 \
    -d float -o "$T/strokes.exr" || fail "oiiotool strokes"

# The oracle: dfx:Esun and dfx:Lenv in `oiiotool --info -v` text ($1) are the scene's
# (3, 2.6, 2.2) and (0.2, 0.26, 0.34) within 1e-3.
lights_recovered() {
    /usr/bin/python3 - "$1" <<'EOF'
import re, sys
text = sys.argv[1]
def get(name):
    m = re.search(name + r': ([-0-9.e, ]+)', text)
    return [float(v) for v in m.group(1).split(',')]
E, L = get('dfx:Esun'), get('dfx:Lenv')
for est, ref in zip(E + L, [3, 2.6, 2.2, 0.2, 0.26, 0.34]):
    if abs(est - ref) > 1e-3 * ref:
        print('got', E, L); sys.exit(1)
EOF
}

# 1. The chain: exit 0, the SOLVE layout, E_sun/L_env recovered (1e-3), infos with -v.
out=$("$DFXTOOL" -v "$T/photo.exr" "$T/proxy.exr" "$T/strokes.exr" \
    --strokesolve:sundir=0,0.6,0.8:gauge=region:known_albedo=0.3,0.5,0.2 -o "$T/solve.exr" 2>&1) \
    || fail "strokesolve failed: $out"
echo "$out" | grep -q "iterations" || fail "-v did not print the iteration info: $out"
info=$(oiiotool --info -v "$T/solve.exr")
# Every SOLVE channel (core/include/dfx/layouts.h), by name: OpenEXR stores channels
# sorted by name, so the order read back is not the order written.
for ch in albedo.R albedo.G albedo.B specular.k stroke.mask stroke_albedo.R stroke_albedo.G \
    stroke_albedo.B sky.V bounce.R bounce.G bounce.B; do
    echo "$info" | grep "channel list" | grep -q "\b$ch\b" || fail "SOLVE channel $ch missing: $info"
done
lights_recovered "$info" || fail "E_sun / L_env not recovered"
# Albedo texture = photo / (E max(n.l,0) + C L): the true albedo on the lit half (the
# shadow half is divided by the lit shading too, s = 1, as the renderer will light it).
stats=$(oiiotool "$T/solve.exr" --ch albedo.R,albedo.G,albedo.B --cut 64x24+0+24 --printstats)
echo "$stats" | grep -q "Min: 0.30000. 0.50000. 0.20000." || fail "albedo texture: $stats"
echo "$stats" | grep -q "Max: 0.30000. 0.50000. 0.20000." || fail "albedo texture: $stats"

# 2. --help-op lists the declared parameters.
help=$("$DFXTOOL" --help-op strokesolve 2>&1) || fail "--help-op failed"
for p in sundir sun_azimuth gamma1 gamma2 gamma3 threshold max_iterations Cmodel gauge \
    mean_albedo known_albedo sun_fraction; do
    echo "$help" | grep -q "$p" || fail "--help-op lacks $p"
done

# 3. Mismatched sizes: non-zero exit, the operator and the cause named, no output file.
oiiotool --pattern constant:color=0.00392157 32x24 1 -d float -o "$T/small.exr"
if out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/small.exr" --strokesolve:sundir=0,0.6,0.8 \
    -o "$T/bad.exr" 2>&1); then fail "mismatched sizes accepted"; fi
echo "$out" | grep -q "strokesolve.*size mismatch" || fail "unclear message: $out"
[ ! -e "$T/bad.exr" ] || fail "partial output left behind"

# 4. No strokes: a clear error.
oiiotool --pattern constant:color=0 64x48 1 -d float -o "$T/empty.exr"
if out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/empty.exr" --strokesolve:sundir=0,0.6,0.8 \
    -o "$T/bad.exr" 2>&1); then fail "no strokes accepted"; fi
echo "$out" | grep -q "no stroke pixels" || fail "unclear message: $out"

# 5. Plane without shadow strokes: the non-separable warning reaches the user.
oiiotool --pattern constant:color=0.00392157 64x48 1 -d float -o "$T/lit.exr"
out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/lit.exr" --strokesolve:sundir=0,0.6,0.8 \
    -o "$T/prior.exr" 2>&1) || fail "non-separable case failed: $out"
echo "$out" | grep -q "not separable" || fail "no separability warning: $out"

# 6. sun=auto on a flat proxy: clear error; conflicting sun parameters: clear error.
if out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/strokes.exr" --strokesolve:sun=auto \
    -o "$T/bad.exr" 2>&1); then fail "sun=auto on a plane accepted"; fi
echo "$out" | grep -q "do not vary" || fail "unclear message: $out"
if out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/strokes.exr" \
    --strokesolve:sundir=0,1,0:sun_elevation=30 -o "$T/bad.exr" 2>&1); then
    fail "conflicting sun parameters accepted"
fi
echo "$out" | grep -q "either sundir" || fail "unclear message: $out"

# 7. sky=colour with the true sky's colour (any scale) and the region gauge, which then
# holds the known albedo's luminance: the same lights, within 1e-3 (the fixed colour
# fixes the white balance the region's colour fixed above); dfx:sky recorded. A
# sky_colour of two values is refused, naming the modifier, with no output.
out=$("$DFXTOOL" -v "$T/photo.exr" "$T/proxy.exr" "$T/strokes.exr" \
    --strokesolve:sundir=0,0.6,0.8:gauge=region:known_albedo=0.3,0.5,0.2:sky=colour:sky_colour=2,2.6,3.4 \
    -o "$T/sky.exr" 2>&1) || fail "sky=colour failed: $out"
echo "$out" | grep -q "sky's colour is fixed" || fail "-v did not print the sky's colour: $out"
info=$(oiiotool --info -v "$T/sky.exr")
echo "$info" | grep -q 'dfx:sky: "colour"' || fail "dfx:sky missing: $info"
lights_recovered "$info" || fail "sky=colour: E_sun / L_env not recovered"
if out=$("$DFXTOOL" "$T/photo.exr" "$T/proxy.exr" "$T/strokes.exr" \
    --strokesolve:sundir=0,0.6,0.8:sky=colour:sky_colour=1,2 -o "$T/bad2.exr" 2>&1); then
    fail "a two-value sky_colour accepted"
fi
echo "$out" | grep -q "sky_colour" || fail "unclear message: $out"
[ ! -e "$T/bad2.exr" ] || fail "partial output left behind"
echo "strokesolve CLI: all cases passed"
