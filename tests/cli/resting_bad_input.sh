#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# --heightfield / --resting bad input from the command line: a clear
# "dfxtool ERROR: --<verb> : ..." message, non-zero exit and no output file for
# errors; a stated warning for recoverable input.
#   bash tests/cli/resting_bad_input.sh path/to/dfxtool
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
oiiotool --pattern constant:color=0 160x120 1 --fill:color=1 30x30+20+20 --fill:color=1 1x1+100+100 \
    --attrib oiio:ColorSpace sRGB -d uint8 -o "$TMP/strokes.png" || fail "oiiotool"
oiiotool --pattern constant:color=0.5 160x120 3 --attrib oiio:ColorSpace sRGB -d uint8 -o "$TMP/photo.png" || fail "oiiotool"
oiiotool --pattern constant:color=1 160x120 1 --attrib oiio:ColorSpace sRGB -d uint8 -o "$TMP/white.png" || fail "oiiotool"

# 1. The height field given where the proxy is expected.
"$DFXTOOL" "$TMP/strokes.png" --heightfield "$TMP/strokes.png" --heightfield --resting -o "$TMP/x.obj" > "$TMP/o1" 2>&1 \
    && fail "resting without a proxy succeeded"
grep -q "dfxtool ERROR: --resting : input 'proxy'" "$TMP/o1" || { cat "$TMP/o1"; fail "message 1"; }
[ ! -e "$TMP/x.obj" ] || fail "partial output written"

# 2. One-pixel stroke: warning, the other droplet is still made.
"$DFXTOOL" -v "$TMP/photo.png" --proxy --label proxy proxy "$TMP/strokes.png" --heightfield --resting -o "$TMP/y.obj" > "$TMP/o2" 2>&1 \
    || { cat "$TMP/o2"; fail "one-pixel stroke run failed"; }
grep -q "one-pixel strokes" "$TMP/o2" || { cat "$TMP/o2"; fail "no one-pixel warning"; }
[ "$(grep -c '^o ' "$TMP/y.obj")" = 1 ] || fail "expected one droplet"

# 3. A stroke area above max_area: clear error naming the limit.
"$DFXTOOL" "$TMP/white.png" --heightfield:max_area=10000 -o "$TMP/hf.exr" > "$TMP/o3" 2>&1 && fail "max_area not enforced"
grep -q "dfxtool ERROR: --heightfield : .*max_area=10000" "$TMP/o3" || { cat "$TMP/o3"; fail "message 3"; }
[ ! -e "$TMP/hf.exr" ] || fail "partial output written"

# 4. No strokes: no error, an empty mesh file.
oiiotool --pattern constant:color=0 160x120 1 --attrib oiio:ColorSpace sRGB -d uint8 -o "$TMP/black.png"
"$DFXTOOL" "$TMP/photo.png" --proxy --label proxy proxy "$TMP/black.png" --heightfield --resting -o "$TMP/z.obj" > "$TMP/o4" 2>&1 \
    || { cat "$TMP/o4"; fail "no strokes is an error"; }
[ "$(grep -c '^o ' "$TMP/z.obj")" = 0 ] || fail "droplets from no strokes"
echo ok
