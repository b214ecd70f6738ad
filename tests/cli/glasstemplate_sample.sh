#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# GlassTemplate from the command line: the sample chain runs and writes the
# final image and the passes with the documented channels; bad input gives a
# clear message (size mismatch → warning, droplet limit → error, non-zero exit).
#   bash tests/cli/glasstemplate_sample.sh path/to/dfxtool
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
SRC=${DFX_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

# 1. The sample, at 3/8 size (the template is resampled: a stated warning).
oiiotool "$SRC/samples/glass/storm.jpg" --resize 480x320 -o "$TMP/bg.jpg" || fail "oiiotool resize"
"$DFXTOOL" --threads 2 "$SRC/samples/glass/tree_template.png" "$TMP/bg.jpg" \
    --glasstemplate:radius=1.5,5:fog_blur=15 -o "$TMP/passes.exr" --pop -o "$TMP/final.exr" -o "$TMP/final.png" \
    > "$TMP/out.txt" 2>&1 || { cat "$TMP/out.txt"; fail "sample chain exited non-zero"; }
grep -q "resampled" "$TMP/out.txt" || { cat "$TMP/out.txt"; fail "no resample warning"; }
for f in passes.exr final.exr final.png; do [ -s "$TMP/$f" ] || fail "$f not written"; done
# (EXR stores channels sorted by name, so check each name, not the order.)
for ch in droplet.A gloss.Y fog.dots height region; do
    iinfo -v "$TMP/passes.exr" | grep "channel list" | grep -q "$ch" || fail "passes lack $ch"
done
iinfo "$TMP/final.exr" | grep -q "480 x  320, 3 channel" || { iinfo "$TMP/final.exr"; fail "final size"; }

# 2. Same seed twice → identical files (pixel data).
"$DFXTOOL" --threads 1 "$SRC/samples/glass/tree_template.png" "$TMP/bg.jpg" \
    --glasstemplate:radius=1.5,5:fog_blur=15 --pop -o "$TMP/again.exr" > /dev/null 2>&1 || fail "second run"
idiff -a "$TMP/final.exr" "$TMP/again.exr" > /dev/null || fail "same seed, different image"

# 3. Too many droplets for the stated limit → error naming the limit, no output.
if "$DFXTOOL" "$SRC/samples/glass/tree_template.png" "$TMP/bg.jpg" \
    --glasstemplate:max_droplets=5 -o "$TMP/never.exr" > "$TMP/err.txt" 2>&1; then
    fail "max_droplets=5 should fail"
fi
grep -q "dfxtool ERROR: --glasstemplate.*max_droplets=5" "$TMP/err.txt" || { cat "$TMP/err.txt"; fail "message"; }
[ ! -e "$TMP/never.exr" ] || fail "partial output written"

# 4. --help-op lists every parameter.
"$DFXTOOL" --help-op glasstemplate | grep -q "fog_blur" || fail "--help-op"
echo "PASS"
