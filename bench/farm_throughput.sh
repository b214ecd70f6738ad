#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Farm throughput on this machine: the README's main job (the sample leaf, the
# whole chain from the photo to the final EXR) as a shot of FRAMES frames, run by
#   dfxtool --farm local -j 1   (one worker, --threads 1)
#   dfxtool --farm local -j 2   (two workers, --threads 1 each)
# and, for one frame, as 1, 2 and 4 tiles (-j 2), which shows the part of a
# frame a tile does not divide (setup, photons, sky-light grid, solve).
# Prints frames/hour (wall), the CPU seconds per frame (user + sys of all the
# workers: on a machine other jobs share, wall time is not the farm's), the peak
# memory per task (from each task's --runstats), and checks that every run's
# finals are identical.
#
#   bash bench/farm_throughput.sh [path/to/dfxtool]    (FRAMES=4, TILES="1 2 4" by default)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="${1:-$root/build/bin/dfxtool}"
frames="${FRAMES:-4}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
s="$root/samples"
cd "$work"

# The main job, each frame to OUT/final.#.exr (the same photo every frame: each
# frame renders its own noise, seeds vary with the frame).
chain() {
  # shellcheck disable=SC2046
  printf '%s\n' --runstats "$s/photo/leaf.jpg" --label photo $(cat "$s/photo/leaf_proxy.txt") --label proxy \
    photo proxy "$s/photo/leaf_materials.png" --strokesolve --label solve \
    proxy solve "$s/panoramas/sunset.exr" --shrescale --label env \
    proxy "$s/photo/leaf_droplets.png" --heightfield --resting \
    proxy --hanging "$s/photo/leaf_hanging.json" --smooth:level=2 --label drops \
    photo proxy solve env drops --dropletrender --diffcomp -o "$1/final.#.exr"
}

calc() { awk "BEGIN { print $* }"; }

run() {  # run NAME FRAMES ARGS...: prints "wall-seconds cpu-seconds" (cpu: all the workers)
  local name="$1" range="$2"
  shift 2
  mkdir -p "$work/$name"
  mapfile -t cmd < <(chain "$work/$name")
  local TIMEFORMAT="%R %U %S" times
  times=$( { time "$dfxtool" --farm local --farmdir "$work/$name.farm" "$@" --threads 1 \
    --frames "$range" "${cmd[@]}" > "$work/$name.log" 2>&1; } 2>&1 ) \
    || { cat "$work/$name.log"; exit 1; }
  set -- $times
  echo "$1 $(calc "$2 + $3")"
}

peak_mb() {  # the largest "Peak memory" of a farm's task logs
  grep -h "Peak memory" "$1"/logs/task-*.log | awk '{ if ($3 > m) m = $3 } END { printf "%.0f", m }'
}

echo "farm throughput: the README main job (samples/photo/leaf.jpg, $(oiiotool --info "$s/photo/leaf.jpg" | awk '{print $3 "x" $5}' | tr -d ,)), $frames frames, $(nproc) cores, load $(cut -d' ' -f1 /proc/loadavg)"
read -r t1 c1 < <(run j1 "1-$frames" -j 1)
read -r t2 c2 < <(run j2 "1-$frames" -j 2)
printf '  1 worker : %6.1f s  %6.0f frames/hour  %5.1f s/frame  %5.1f CPU-s/frame  peak %s MB per task\n' \
  "$t1" "$(calc "3600 * $frames / $t1")" "$(calc "$t1 / $frames")" "$(calc "$c1 / $frames")" "$(peak_mb "$work/j1.farm")"
printf '  2 workers: %6.1f s  %6.0f frames/hour  speed-up %.2f  %5.1f CPU-s/frame  peak %s MB per task\n' \
  "$t2" "$(calc "3600 * $frames / $t2")" "$(calc "$t1 / $t2")" "$(calc "$c2 / $frames")" "$(peak_mb "$work/j2.farm")"
printf '  CPU bound with the cores free: %.0f frames/hour per core\n' "$(calc "3600 * $frames / $c1")"
for f in $(seq -f %04g 1 "$frames"); do
  idiff -fail 0 "$work/j1/final.$f.exr" "$work/j2/final.$f.exr" > /dev/null \
    || { echo "frame $f differs between 1 and 2 workers"; exit 1; }
done
for n in ${TILES:-1 2 4}; do
  read -r tn cn < <(run "tiles$n" 1 -j 2 --tiles "$n")
  printf '  1 frame as %d tile(s), 2 workers: %6.1f s, %6.1f CPU-s  (%d task(s); peak %s MB per task)\n' \
    "$n" "$tn" "$cn" "$n" "$(peak_mb "$work/tiles$n.farm")"
  idiff -fail 0 "$work/j1/final.0001.exr" "$work/tiles$n/final.0001.exr" > /dev/null \
    || { echo "frame 1 as $n tiles differs from the untiled frame"; exit 1; }
done
echo "  (every run's finals are bit-identical: idiff -fail 0)"
