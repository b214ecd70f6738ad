#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# DropletRender's thin lens vs Blender Cycles' (issue 12). Not a ctest test: it
# prints the figures of plugins/dropletrender/README.md "Depth of field".
#
#   scripts/compare_cycles_dof.sh [BUILD_DIR] [OUT_DIR]
#
# Scene (c) of scripts/compare_cycles.sh — a water hemisphere (base radius 3 cm)
# on a diffuse plane, sun (5° disc) + uniform sky, caustics on in both renderers —
# seen through a pinhole and through a thin lens of radius APERTURE (default
# 12 mm) focused at FOCUS (default 0.30 m along the view axis; the droplet is at
# 0.436 m, so its circle of confusion is ~8 px across at 160×120). Both renderers
# get the same lens (Cycles: f-stop = lens / (2 · radius), round aperture).
# Figures: on the droplet's pixels (where either render's M > 0), RMSE (linear)
# and mean ratio against Cycles at REF_SPP, with and without the lens: the lens
# should add no error of its own.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
out="${2:-$root/out/cycles_dof}"
mkdir -p "$out"
bench="$build/bin/bench_dropletrender"
REF_SPP="${REF_SPP:-4096}"
RES="${RES:-160x120}"
SUN="${SUN:-5}"
FOCUS="${FOCUS:-0.30}"
APERTURE="${APERTURE:-0.012}"
for lens in pinhole thin; do
    extra_ours=() extra_blender=()
    if [ $lens = thin ]; then
        extra_ours=(--focus="$FOCUS" --aperture="$APERTURE")
        extra_blender=(--focus "$FOCUS" --aperture "$APERTURE")
    fi
    "$bench" --scene=c --out="$out/${lens}_ours.exr" --spp=256 --res="$RES" \
        --sun-diameter="$SUN" --mesh-out="$out/c_mesh.txt" "${extra_ours[@]}"
    if [ "${REUSE:-0}" != 1 ] || [ ! -f "$out/${lens}_cycles.exr" ]; then
        blender -b --factory-startup -P "$root/scripts/blender/render_droplet_scene.py" -- \
            --scene c --mesh "$out/c_mesh.txt" --out "$out/${lens}_cycles.exr" --spp "$REF_SPP" \
            --seed 1 --res "$RES" --sun_angle "$SUN" --mnee 0 "${extra_blender[@]}" \
            >"$out/${lens}_cycles.log" 2>&1
    fi
    echo "$lens: Cycles $(iinfo -v "$out/${lens}_cycles.exr" | sed -n 's/.*render_time: "\(.*\)"/\1/p')"
done
/usr/bin/python3 - "$out" <<'PY'
import sys, numpy as np, OpenImageIO as oiio
out = sys.argv[1]
load = lambda n: oiio.ImageBuf(f"{out}/{n}.exr").get_pixels(oiio.FLOAT)[..., :3]
M = lambda n: oiio.ImageBuf(f"{out}/{n}_ours_M.exr").get_pixels(oiio.FLOAT)[..., 0]
drop = (M("pinhole") > 0) | (M("thin") > 0)
fmt = lambda v: " ".join(f"{x:.4f}" for x in v)
rows = {}
for lens in ("pinhole", "thin"):
    o, r = load(f"{lens}_ours"), load(f"{lens}_cycles")
    rmse = float(np.sqrt(((o - r)[drop] ** 2).mean()))
    rows[lens] = rmse
    print(f"{lens}: droplet pixels ({drop.sum()} px) RMSE {rmse:.5f}, mean ours/Cycles "
          f"{fmt(o[drop].mean(0) / r[drop].mean(0))}; whole image RMSE "
          f"{float(np.sqrt(((o - r) ** 2).mean())):.5f}")
blur = lambda lens: float(np.abs(load(f"pinhole_{lens}") - load(f"thin_{lens}"))[drop].mean())
print(f"what the lens changes on the droplet pixels (mean |pinhole - thin|): ours {blur('ours'):.5f}, "
      f"Cycles {blur('cycles'):.5f}")
print(f"thin-lens error / pinhole error: {rows['thin'] / rows['pinhole']:.3f}")
PY
