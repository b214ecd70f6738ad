# Shared by the farm cases (sourced): a tiny 4-frame shot and its single local
# run, the oracle the farm's merged outputs must equal bit for bit.
#
# make_shot DIR   writes DIR/photo.000{1..4}.exr (each frame its own photo),
#                 DIR/solve.exr, DIR/env.exr, DIR/strokes.png
# chain OUT       prints the dfxtool chain (one argument per line) that renders
#                 frame '#' to OUT/final.#.exr, OUT/final.#.png, OUT/passes.#.exr
#                 and OUT/drops.#.obj
# compare_frames REF OUT   idiff -fail 0 on every image of frames 1-4

make_shot() {
  local d="$1" f
  mkdir -p "$d"
  for f in 1 2 3 4; do
    oiiotool --pattern fill:topleft=0.2,0.3,0.1:topright=0.4,0.5,0.2:bottomleft=0.1,0.2,0.05:bottomright=0.3,0.1,0.2 64x48 3 \
      --mulc "$(awk "BEGIN{print 0.8 + 0.1 * $f}")" -d float -o "$d/photo.000$f.exr" || return 1
  done
  oiiotool --pattern constant:color=0.3,0.4,0.2,0,0 64x48 5 \
    --chnames albedo.R,albedo.G,albedo.B,specular.k,stroke.mask \
    --attrib dfx:Esun "3 2.8 2.5" --attrib dfx:sundir "-0.3 0.9 0.3" -d float -o "$d/solve.exr" &&
  oiiotool --pattern constant:color=0.2,0.25,0.35 64x32 3 -d float -o "$d/env.exr" &&
  oiiotool --pattern constant:color=0 64x48 1 --box:color=1:fill=1 20,14,30,24 \
    --box:color=1:fill=1 40,26,47,33 -d uint8 -o "$d/strokes.png"
}

chain() {
  local s="$SHOT" o="$1"
  printf '%s\n' "$s/photo.#.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
    proxy "$s/strokes.png" --heightfield --resting --label drops -o "$o/drops.#.obj" \
    photo proxy "$s/solve.exr" "$s/env.exr" drops "--dropletrender:spp=4:passes=$o/passes.#.exr" \
    --diffcomp -d half -o "$o/final.#.exr" -o "$o/final.#.png"
}

compare_frames() {
  local ref="$1" out="$2" f x ok=0
  for f in 0001 0002 0003 0004; do
    for x in final.$f.exr final.$f.png passes.$f.exr; do
      if ! idiff -fail 0 -failpercent 0 "$ref/$x" "$out/$x" >/dev/null 2>&1; then
        echo "FAIL: $out/$x differs from the single run's $ref/$x:"
        idiff -fail 0 "$ref/$x" "$out/$x" 2>&1 | tail -4
        ok=1
      fi
    done
    cmp -s "$ref/drops.$f.obj" "$out/drops.$f.obj" || { echo "FAIL: $out/drops.$f.obj differs"; ok=1; }
  done
  return $ok
}
