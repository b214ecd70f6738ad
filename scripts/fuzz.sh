#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The libFuzzer targets (fuzz/), from the sanitizer build in build-san/ (Clang +
# ASan + UBSan, scripts/sanitize.sh builds it), each run for a bounded time,
# seeded from samples/:
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [RUNS_PER_TARGET]
#
# Defaults: 60 s each (CI), no run limit, libFuzzer seed 1 (FUZZ_SEED=0: a
# random one) so that a CI run explores the same inputs each time: a crash it
# finds is reproducible, not luck. Longer campaigns: a bigger time, another seed,
# and the corpus in build-san/fuzz-corpus/ grows across runs. Prints per target the
# executions, the coverage (libFuzzer's "cov:" edges) and whether it crashed; a
# crash fails the script with the reproducer left in build-san/fuzz-crashes/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
runs="${2:--1}"
seed="${FUZZ_SEED:-1}"
bash scripts/sanitize.sh build
# fuzz_mesh_input is not in the default list: it exercises Open Asset Import,
# which is not instrumented and which its first CI run found hanging on a
# malformed PLY header (now refused before the importer; docs/design.md §14).
# Run it by hand: FUZZ_TARGETS="fuzz_mesh_input" bash scripts/fuzz.sh 600
read -r -a targets <<< "${FUZZ_TARGETS:-fuzz_cli fuzz_metadata fuzz_placements fuzz_stroke_labels fuzz_image_input}"

# Seeds from samples/ (read-only; new inputs go to build-san/fuzz-corpus/<target>).
seeds=build-san/fuzz-seeds
rm -rf "$seeds"; mkdir -p "$seeds"/{cli,placements,images,labels,meshes}
tr ' ' '\n' < samples/photo/leaf_proxy.txt > "$seeds/cli/proxy_args"
i=0
for a in $(cat samples/photo/leaf_proxy.txt) 1-10x2 1,3,5 512M "--o:datatype=half" "--v:a='x:y'"; do
  printf '%s' "$a" > "$seeds/cli/arg$i"; i=$((i + 1))
done
cp samples/photo/leaf_hanging.json "$seeds/placements/"
printf 'x,y,radius,epsilon\n50,50,10,1.6\n10 20 5 1.2 8 4\n' > "$seeds/placements/p.csv"
# Image seeds: small files of each format, a byte in front choosing the extension.
for k in 0 1 2 3; do
  ext=(exr png jpg tif)
  oiiotool --pattern fill:top=0,0,0:bottom=1,1,1 8x4 3 -d "$([ $k = 0 ] && echo half || echo uint8)" -o "$seeds/img.${ext[$k]}" 2>/dev/null
  { printf "\\x$(printf %02x $k)"; cat "$seeds/img.${ext[$k]}"; } > "$seeds/images/seed$k"
done
head -c 4096 samples/photo/leaf_materials.png > "$seeds/labels/materials_head"
# Mesh seeds: a closed tetrahedron as OBJ (byte 0) and ASCII PLY (byte 1).
printf '\x00v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n' > "$seeds/meshes/tetra_obj"
printf '\x01ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n' > "$seeds/meshes/tetra_ply"

declare -A seed_of=([fuzz_cli]=cli [fuzz_metadata]=cli [fuzz_placements]=placements
                    [fuzz_stroke_labels]=labels [fuzz_image_input]=images
                    [fuzz_mesh_input]=meshes)
export OCIO="$PWD/ocio_configs/dfx/config.ocio"
export ASAN_OPTIONS="detect_leaks=0:allocator_may_return_null=1"
mkdir -p build-san/fuzz-crashes
status=0
for t in "${targets[@]}"; do
  corpus="build-san/fuzz-corpus/$t"; mkdir -p "$corpus"
  log="build-san/$t.fuzz.log"
  if build-san/bin/"$t" -max_total_time="$seconds" -runs="$runs" -max_len=65536 -timeout=30 -seed="$seed" \
       -rss_limit_mb=2048 -artifact_prefix=build-san/fuzz-crashes/"$t"- -print_final_stats=1 \
       "$corpus" "$seeds/${seed_of[$t]}" > "$log" 2>&1; then
    result="0 crashes"
  else
    result="CRASH (see $log and build-san/fuzz-crashes/)"; status=1
  fi
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')"
  cov="$(grep -o 'cov: [0-9]*' "$log" | tail -1 | grep -o '[0-9]*' || echo '?')"
  echo "fuzz: $t: $execs executions, coverage $cov edges, $result"
done
exit "$status"
