#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# The farm without a scheduler (dfxtool --farm local -j N), frame patterns,
# per-frame seeds and manifests. Oracles:
#  - tiles: a 4-frame x 2-tile farm's merged EXR, PNG, passes and OBJ equal a
#    single local run of the same chain bit for bit (idiff -fail 0, cmp), also
#    when one task is killed (SIGKILL) on its first attempt and retried;
#  - resume: a second run skips every task; removing one output renders that
#    frame's tasks only, and the result is still the single run's;
#  - seeds: under --frames two frames of the same inputs differ (each frame its
#    own seed), and are identical when seed= is given;
#  - manifests: a CSV row and the same JSON row give the run written out by
#    hand with the row's values and --frames ROW (bit for bit);
#  - bad input: clear errors, exit 1, nothing written.
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
SRC=${DFX_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
FAILED=0
fail() { echo "FAIL: $*"; FAILED=1; }
source "$SRC/tests/cli/farm_common.bash"
SHOT="$T/shot"
make_shot "$SHOT" || { echo "FAIL: could not make the test shot"; exit 1; }
cd "$T"
mkdir -p ref out

# --- Tiles and frames: farm == single run ---------------------------------------------
mapfile -t REF < <(chain "$T/ref")
"$DFXTOOL" -q --frames 1-4 "${REF[@]}" || fail "single run"
cat > "$T/wrapper.sh" <<EOF
#!/bin/bash
if [ "\$1" = --farm-task ] && [ "\$3" = 2 ] && [ "\$4" = 1 ]; then kill -9 \$\$; fi
exec "$DFXTOOL" "\$@"
EOF
chmod +x "$T/wrapper.sh"
mapfile -t OUT < <(chain "$T/out")
"$DFXTOOL" --farm local -j 2 --tiles 2 --farmdir "$T/farm" --farm-exe "$T/wrapper.sh" \
  -q --frames 1-4 "${OUT[@]}" > "$T/farm.out" 2>&1 || { cat "$T/farm.out"; fail "farm local"; }
grep -q "task 2 (frame 2, tile 1/2) failed (signal 9)" "$T/farm.out" || fail "the kill was not seen: $(cat "$T/farm.out")"
grep -q "attempt 2 for 1 task(s)" "$T/farm.out" || fail "the killed task was not retried"
compare_frames "$T/ref" "$T/out" || fail "farm (tiles) differs from the single run"

# Resume: nothing to do; then one frame lost.
"$DFXTOOL" --farm local -j 2 --tiles 2 --farmdir "$T/farm" --farm-exe "$T/wrapper.sh" \
  -q --frames 1-4 "${OUT[@]}" > "$T/resume.out" 2>&1 || fail "resume"
grep -q "8 task(s), 8 already complete" "$T/resume.out" || fail "resume ran tasks: $(cat "$T/resume.out")"
rm "$T/out/final.0002.png"
"$DFXTOOL" --farm local -j 2 --tiles 2 --farmdir "$T/farm" -q --frames 1-4 "${OUT[@]}" \
  > "$T/resume2.out" 2>&1 || fail "resume after a lost output"
grep -q "8 task(s), 6 already complete" "$T/resume2.out" || fail "resume did not redo frame 2 only: $(cat "$T/resume2.out")"
compare_frames "$T/ref" "$T/out" || fail "resumed farm differs from the single run"

# Frames only (no tiles): the tasks write the targets themselves.
mkdir -p out1
mapfile -t OUT1 < <(chain "$T/out1")
"$DFXTOOL" --farm local -j 2 --farmdir "$T/farm1" -q --frames 1-4 "${OUT1[@]}" > "$T/f1.out" 2>&1 \
  || { cat "$T/f1.out"; fail "farm local without tiles"; }
compare_frames "$T/ref" "$T/out1" || fail "farm (frames) differs from the single run"

# --- Seeds per frame -----------------------------------------------------------------------
render() {  # render OUT_PATTERN DROPLETRENDER_MODIFIERS
  "$DFXTOOL" -q --frames 1-2 "$SHOT/photo.0001.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
    proxy "$SHOT/strokes.png" --heightfield --resting --label drops \
    photo proxy "$SHOT/solve.exr" "$SHOT/env.exr" drops "--dropletrender:spp=4$2" -o "$1"
}
render "$T/seed.{FRAME_NUMBER}.exr" "" || fail "render with {FRAME_NUMBER}"
render "$T/fixed.%02d.exr" ":seed=0" || fail "render with %02d"
[ -f "$T/seed.1.exr" ] && [ -f "$T/seed.2.exr" ] && [ -f "$T/fixed.01.exr" ] || fail "frame patterns {FRAME_NUMBER} / %02d"
idiff -fail 0 "$T/seed.1.exr" "$T/seed.2.exr" >/dev/null 2>&1 && fail "frames 1 and 2 have the same noise (the seed must vary with the frame)"
idiff -fail 0 "$T/fixed.01.exr" "$T/fixed.02.exr" >/dev/null 2>&1 || fail "seed=0 given: frames 1 and 2 must be identical"

# --- Manifests ---------------------------------------------------------------------------
printf 'photo,spp,out\n%s,4,%s\n"%s",9,%s\n' "$SHOT/photo.0001.exr" "$T/m1.exr" "$SHOT/photo.0003.exr" "$T/m2.exr" > "$T/set.csv"
printf '[{"photo": "%s", "spp": 4, "out": "%s"}, {"photo": "%s", "spp": 9, "out": "%s"}]\n' \
  "$SHOT/photo.0001.exr" "$T/j1.exr" "$SHOT/photo.0003.exr" "$T/j2.exr" > "$T/set.json"
row_chain() {  # row_chain PHOTO SPP OUT
  printf '%s\n' "$1" --label photo --proxy:shape=plane:depth=0.3 --label proxy proxy "$SHOT/strokes.png" \
    --heightfield --resting --label drops photo proxy "$SHOT/solve.exr" "$SHOT/env.exr" drops \
    "--dropletrender:spp=$2" --diffcomp -o "$3"
}
mapfile -t M < <(row_chain '{photo}' '{spp}' '{out}')
"$DFXTOOL" -q --manifest "$T/set.csv" "${M[@]}" || fail "CSV manifest run"
mapfile -t MJ < <(row_chain '{photo}' '{spp}' '{out}')
"$DFXTOOL" -q --manifest "$T/set.json" "${MJ[@]}" || fail "JSON manifest run"
mapfile -t H2 < <(row_chain "$SHOT/photo.0003.exr" 9 "$T/h2.exr")
"$DFXTOOL" -q --frames 2 "${H2[@]}" || fail "row 2 by hand"
idiff -fail 0 "$T/m2.exr" "$T/h2.exr" >/dev/null 2>&1 || fail "CSV row 2 differs from the same run by hand"
idiff -fail 0 "$T/j2.exr" "$T/h2.exr" >/dev/null 2>&1 || fail "JSON row 2 differs from the same run by hand"
[ -f "$T/m1.exr" ] && [ -f "$T/j1.exr" ] || fail "manifest row 1 output missing"
# A manifest on the farm: rows are tasks.
rm -f "$T/m1.exr" "$T/m2.exr"
"$DFXTOOL" --farm local -j 2 --tiles 2 --farmdir "$T/farmm" -q --manifest "$T/set.csv" "${M[@]}" \
  > "$T/fm.out" 2>&1 || { cat "$T/fm.out"; fail "farm with a manifest"; }
idiff -fail 0 "$T/m2.exr" "$T/h2.exr" >/dev/null 2>&1 || fail "farm manifest row 2 differs from the run by hand"

# --- Bad input ---------------------------------------------------------------------------
expect_error() {  # expect_error NAME PATTERN ARGS...
  local name="$1" pattern="$2"
  shift 2
  if "$DFXTOOL" "$@" > "$T/err" 2>&1; then fail "$name: accepted"; return; fi
  grep -q -- "$pattern" "$T/err" || { fail "$name: message lacks '$pattern':"; cat "$T/err"; }
}
expect_error "bad mode" "the mode is slurm or local" --farm pbs --frames 1-2 "${OUT[@]}"
expect_error "tiles 0" "--tiles '0' is not a whole number" --farm local --tiles 0 --frames 1-2 "${OUT[@]}"
expect_error "tiles without a render" "--tiles splits --dropletrender" --farm local --tiles 2 \
  --farmdir "$T/bad1" "$SHOT/photo.0001.exr" -o "$T/bad.exr"
expect_error "no output" "writes no file" --farm local --farmdir "$T/bad2" "$SHOT/photo.0001.exr"
expect_error "another command" "holds the plan of another command" --farm local --tiles 2 \
  --farmdir "$T/farm" -q --frames 1-3 "${OUT[@]}"
expect_error "tile= and --tiles" "remove tile=" --farm local --tiles 2 --farmdir "$T/bad3" \
  "$SHOT/photo.0001.exr" --label photo --proxy:shape=plane --label proxy photo proxy "$SHOT/solve.exr" \
  "$SHOT/env.exr" --dropletrender:tile=1/2 -o "$T/bad.exr"
expect_error "bad tile" "is not I/N" "$SHOT/photo.0001.exr" --label photo --proxy:shape=plane --label proxy \
  photo proxy "$SHOT/solve.exr" "$SHOT/env.exr" --dropletrender:tile=3/2 -o "$T/bad.exr"
expect_error "missing column" "has no column 'nope'" --manifest "$T/set.csv" "{photo}" "--proxy:shape=plane:depth={nope}" -o "$T/bad.exr"
printf 'photo,out\na.exr\n' > "$T/short.csv"
expect_error "short row" "line 2: 1 fields, the header has 2 columns" --manifest "$T/short.csv" "{photo}" -o "$T/bad.exr"
printf '[{"photo": [1]}]' > "$T/nested.json"
expect_error "nested JSON" "is not a string, number or boolean" --manifest "$T/nested.json" "{photo}" -o "$T/bad.exr"
expect_error "row out of range" "row 3 is not in manifest" --manifest "$T/set.csv" --frames 3 "{photo}" -o "$T/bad.exr"
"$DFXTOOL" "$T/ref/final.0001.exr" --label a "$T/ref/final.0002.exr" --mergetiles 2 -o "$T/bad.exr" > "$T/err" 2>&1 \
  && fail "mergetiles of two different full images accepted"
grep -q "overlap at pixel" "$T/err" || { fail "mergetiles overlap message"; cat "$T/err"; }
[ ! -e "$T/bad.exr" ] || fail "a bad command left an output"

[ $FAILED -eq 0 ] && echo "farm_local: ok"
exit $FAILED
