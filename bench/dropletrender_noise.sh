#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# DropletRender: error against a converged render as spp grows (issue 10 §2).
# A figure, not a test: it prints a table for plugins/dropletrender/README.md.
#
#   bench/dropletrender_noise.sh [BUILD_DIR] [OUT_DIR]
#
# Scene (b) of bench_dropletrender (a resting cap on a diffuse plane, the sun
# and courtyard.exr with SHRescale's split, caustics on), 320×240. The
# reference is the same renderer at REF_SPP (its own converged estimate: the
# table measures noise, not bias — the bias against Cycles is in
# scripts/compare_cycles.sh). Mean absolute error (linear) per region: the
# droplet (M = 1), the plane within 20 px of it (shadow, caustic, sky-light
# change), the whole image, and the whole image's RMSE (dominated by the sun
# glints' few bright pixels); two seeds per spp, averaged. 1/√spp halves the
# error per 4×.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
out="${2:-$root/out/noise}"
mkdir -p "$out"
bench="$build/bin/bench_dropletrender"
REF_SPP="${REF_SPP:-4096}"
SPPS="${SPPS:-4 16 64 256}"
RES="${RES:-320x240}"
render() {  # spp seed out
    "$bench" --scene=b --res="$RES" --spp="$1" --seed="$2" --out="$3" | sed -n 's/.*: \([0-9.]*\) s,.*/\1/p'
}
echo "reference: $REF_SPP spp ..."
t_ref=$(render "$REF_SPP" 99 "$out/ref.exr")
echo "  $t_ref s"
times=""
for s in $SPPS; do
    for seed in 1 2; do
        t=$(render "$s" "$seed" "$out/spp${s}_seed$seed.exr")
        times="$times $s:$seed:$t"
    done
done
/usr/bin/python3 - "$out" "$SPPS" "$times" <<'PY'
import sys, numpy as np, OpenImageIO as oiio
from scipy.ndimage import distance_transform_edt
out, spps, times = sys.argv[1], [int(s) for s in sys.argv[2].split()], sys.argv[3].split()
load = lambda p: oiio.ImageBuf(p).get_pixels(oiio.FLOAT)[..., :3]
ref = load(f"{out}/ref.exr")
M = oiio.ImageBuf(f"{out}/ref_M.exr").get_pixels(oiio.FLOAT)[..., 0]
near = (M <= 0) & (distance_transform_edt(M <= 0) <= 20)
regions = {"droplet": M >= 0.999, "plane near it": near, "whole image": np.ones_like(M, bool)}
secs = {}
for t in times:
    s, seed, v = t.split(":")
    secs.setdefault(int(s), []).append(float(v))
print("| spp | " + " | ".join(f"MAE {k}" for k in regions) + " | RMSE whole image | time |")
print("|---|" + "---|" * (len(regions) + 2))
prev = None
for s in spps:
    errs = []
    imgs = [load(f"{out}/spp{s}_seed{seed}.exr") for seed in (1, 2)]
    for name, m in regions.items():
        errs.append(np.mean([np.abs((im - ref)[m]).mean() for im in imgs]))
    errs.append(np.mean([np.sqrt(((im - ref) ** 2).mean()) for im in imgs]))
    ratio = "" if prev is None else [f" (×{e / p:.2f})" for e, p in zip(errs, prev)]
    cells = [f"{e:.5f}" + ("" if prev is None else ratio[i]) for i, e in enumerate(errs)]
    print(f"| {s} | " + " | ".join(cells) + f" | {np.median(secs[s]):.2f} s |")
    prev = errs
print("(in brackets: the ratio to the row above; 1/√spp gives ×0.50)")
PY
