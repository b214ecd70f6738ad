#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# --hanging from the command line. attach=surface (the former bell): m*n+1
# vertices per droplet in the OBJ, epsilon outside [1, 2] is an error (non-zero
# exit, message), a placement outside the image is skipped with a warning,
# --smooth:level=0 is identity. attach=hang (default): a face-on plane has no
# underside to hang from, a pointed pixel outside the image — both errors.
#   bash tests/cli/hanging_bad_input.sh path/to/dfxtool
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
oiiotool --pattern constant:color=0.5 200x150 3 --attrib oiio:ColorSpace sRGB -d uint8 -o "$TMP/photo.png" || fail "oiiotool"
printf 'x,y,radius,epsilon\n50,50,10,1.6\n500,50,10\n' > "$TMP/p.csv"
"$DFXTOOL" -v "$TMP/photo.png" --proxy --hanging:m=12:n=5:attach=surface "$TMP/p.csv" -o "$TMP/h.obj" --smooth:level=0 -o "$TMP/h0.obj" > "$TMP/o1" 2>&1 \
    || { cat "$TMP/o1"; fail "hanging run failed"; }
grep -q "placement 1 at (500, 50) is outside the 200x150 image: skipped" "$TMP/o1" || { cat "$TMP/o1"; fail "no outside warning"; }
[ "$(grep -c '^v ' "$TMP/h.obj")" = 61 ] || fail "expected 12*5+1 vertices"
cmp -s "$TMP/h.obj" "$TMP/h0.obj" || fail "level=0 changed the meshes"
"$DFXTOOL" "$TMP/photo.png" --proxy --hanging "50,50,10,2.5" -o "$TMP/bad.obj" > "$TMP/o2" 2>&1 && fail "epsilon 2.5 accepted"
grep -q "dfxtool ERROR: --hanging : .*epsilon = 2.5 is outside \[1, 2\]" "$TMP/o2" || { cat "$TMP/o2"; fail "message"; }
[ ! -e "$TMP/bad.obj" ] || fail "partial output written"
"$DFXTOOL" "$TMP/photo.png" --proxy --hanging "50,50,10" -o "$TMP/bad.obj" > "$TMP/o3" 2>&1 && fail "hang on a face-on plane accepted"
grep -q "dfxtool ERROR: --hanging : placement 0 at (50, 50): no underside within search = 80 px" "$TMP/o3" || { cat "$TMP/o3"; fail "no-underside message"; }
"$DFXTOOL" "$TMP/photo.png" --proxy --hanging "500,50,10" -o "$TMP/bad.obj" > "$TMP/o4" 2>&1 && fail "hang outside the image accepted"
grep -q "placement 0: the pointed pixel (500, 50) is outside the 200x150 image" "$TMP/o4" || { cat "$TMP/o4"; fail "outside message"; }
[ ! -e "$TMP/bad.obj" ] || fail "partial output written"
echo ok
