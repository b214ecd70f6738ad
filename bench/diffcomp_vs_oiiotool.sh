#!/usr/bin/env bash
# Whole-process benchmark: `dfxtool I aug naug M --diffcomp -o out.exr` against
# the equivalent oiiotool chain on the same 3840x2160 float RGBA EXR files and
# the same compression (zip). Prints the median of N runs of each and the ratio.
# Usage: bash bench/diffcomp_vs_oiiotool.sh [build-dir] [runs]
set -euo pipefail
build="${1:-build}"; runs="${2:-5}"
root="$(cd "$(dirname "$0")/.." && pwd)"
dfxtool="$(cd "$build" && pwd)/bin/dfxtool"
export OCIO="$root/ocio_configs/dfx/config.ocio"
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT; cd "$work"
W=3840; H=2160
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=1 ${W}x${H} 4 -d float --compression zip -o I.exr
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=2 ${W}x${H} 4 -d float --compression zip -o aug.exr
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=3 ${W}x${H} 4 -d float --compression zip -o naug.exr
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=4 ${W}x${H} 1 -d float --compression zip -o M.exr

median() { sort -n | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
time_of() { local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null 2>&1; t1=$(date +%s.%N); echo "$t1 - $t0" | bc -l; }

ours=(); theirs=()
for ((r = 0; r < runs; ++r)); do
  ours+=("$(time_of "$dfxtool" I.exr aug.exr naug.exr M.exr --diffcomp --compression zip -o out_dfx.exr)")
  theirs+=("$(time_of oiiotool M.exr --ch 0,0,0,0 --label M4 aug.exr M4 --mul --label t1 \
      aug.exr I.exr --add naug.exr --sub --label inner M4 --mulc -1 --addc 1 inner --mul t1 --add \
      -d float --compression zip -o out_oiio.exr)")
done
m_ours=$(printf '%s\n' "${ours[@]}" | median); m_theirs=$(printf '%s\n' "${theirs[@]}" | median)
idiff -q -fail 1e-6 out_dfx.exr out_oiio.exr >/dev/null && same=yes || same=NO
printf 'dfxtool --diffcomp: median %.2f s over %d runs\n' "$m_ours" "$runs"
printf 'oiiotool chain:     median %.2f s over %d runs\n' "$m_theirs" "$runs"
printf 'ratio dfxtool/oiiotool = %.2f (target <= 1.0); outputs agree within 1e-6: %s\n' \
  "$(echo "$m_ours / $m_theirs" | bc -l)" "$same"
