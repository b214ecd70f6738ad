#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# DropletRender vs Blender Cycles (issue 5 §6 and §8). Not a ctest test: it
# prints figures for the README.
#
#   scripts/compare_cycles.sh [BUILD_DIR] [OUT_DIR]
#
# Scenes (bench/dropletrender_bench.cpp --scene=a|b, rebuilt by
# scripts/blender/render_droplet_scene.py in Blender's frame):
#   (a) a water sphere in courtyard.exr;
#   (b) a resting droplet on a diffuse plane under a sun plus courtyard.exr.
# Cycles' glass blocks shadow rays, so (b) is compared with caustics off in
# both renderers (DropletRender caustics=0: the droplet blocks sun and sky light
# on the way to the plane; Cycles: caustics_reflective/refractive off).
# PSNR is on sRGB-encoded values clamped to [0,1] (what a viewer shows), on the
# droplet pixels (our M > 0.5) and on the whole image.
# Time to equal error (scene b): reference = Cycles at REF_SPP; RMSE (linear)
# of DropletRender at its default 16 spp vs the Cycles spp ladder; times are
# Cycles' own render time (metadata) and DropletRender's wall time.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
out="${2:-$root/out/cycles}"
mkdir -p "$out"
bench="$build/bin/bench_dropletrender"
pano="$root/samples/panoramas/courtyard.exr"
REF_SPP="${REF_SPP:-2048}"
SPPS="${SPPS:-16 32 64 128 256 512}"
RES="${RES:-160x120}"
blender_render() {  # scene mesh out spp caustics
    blender -b --factory-startup -P "$root/scripts/blender/render_droplet_scene.py" -- \
        --scene "$1" --mesh "$2" --pano "$pano" --out "$3" --spp "$4" --caustics "$5" \
        --res "$RES" >"$3.log" 2>&1
    iinfo -v "$3" | sed -n 's/.*render_time: "\(.*\)"/\1/p'
}
ours_render() {  # scene out spp caustics -> prints seconds
    "$bench" --scene="$1" --out="$2" --spp="$3" --caustics="$4" --res="$RES" \
        --mesh-out="$out/$1_mesh.txt" | sed -n 's/.*: \([0-9.]*\) s,.*/\1/p'
}
dump() {  # file [channels] -> one line of values per pixel
    oiiotool "$1" --ch "${2:-R,G,B}" -o "$out/tmp.exr" && oiiotool --dumpdata "$out/tmp.exr" | tail -n +2 | sed 's/.*: //'
}

echo "== DropletRender =="
t_a=$(ours_render a "$out/a_ours.exr" 64 1); echo "scene a, 64 spp: $t_a s"
t_b=$(ours_render b "$out/b_ours.exr" 16 0); echo "scene b, 16 spp (default), caustics off: $t_b s"
ours_render b "$out/b_ours_caustics.exr" 16 1 >/dev/null
echo "== Cycles =="
c_a=$(blender_render a "$out/a_mesh.txt" "$out/a_cycles.exr" "$REF_SPP" 1); echo "scene a, $REF_SPP spp: $c_a"
c_b=$(blender_render b "$out/b_mesh.txt" "$out/b_cycles_ref.exr" "$REF_SPP" 0); echo "scene b, $REF_SPP spp: $c_b"
ladder=""
for s in $SPPS; do
    t=$(blender_render b "$out/b_mesh.txt" "$out/b_cycles_$s.exr" "$s" 0)
    ladder="$ladder $s:$t"
done

for f in a_ours a_cycles a_ours_M b_ours b_ours_M b_cycles_ref; do
    if [[ $f == *_M ]]; then
        dump "$out/$f.exr" A,A,A >"$out/$f.txt"
    else
        dump "$out/$f.exr" >"$out/$f.txt"
    fi
done
for s in $SPPS; do dump "$out/b_cycles_$s.exr" >"$out/b_cycles_$s.txt"; done

/usr/bin/python3 - "$out" "$t_b" "$ladder" <<'EOF'
import sys, numpy as np
out, t_ours, ladder = sys.argv[1], float(sys.argv[2]), sys.argv[3].split()
load = lambda n: np.loadtxt(f"{out}/{n}.txt")
def srgb(x):
    x = np.clip(x, 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
def psnr(a, b, mask=None):
    d = (srgb(a) - srgb(b)) ** 2
    if mask is not None:
        d = d[mask]
    return 10 * np.log10(1.0 / d.mean())
def seconds(t):  # "00:01.66" or "01:02:03.4"
    parts = [float(p) for p in t.split(":")]
    return sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
for scene, ours, ref in (("a", "a_ours", "a_cycles"), ("b", "b_ours", "b_cycles_ref")):
    o, r, m = load(ours), load(ref), load(ours + "_M")[:, 0] > 0.5
    print(f"scene {scene}: PSNR droplet pixels {psnr(o, r, m):.2f} dB ({m.sum()} px), "
          f"whole image {psnr(o, r):.2f} dB")
ref = load("b_cycles_ref")
rmse = lambda x: float(np.sqrt(((x - ref) ** 2).mean()))
e_ours = rmse(load("b_ours"))
print(f"scene b time to equal error: DropletRender 16 spp RMSE {e_ours:.4f} in {t_ours:.2f} s")
match = None
for item in ladder:
    s, t = item.split(":", 1)
    e = rmse(load(f"b_cycles_{s}"))
    print(f"  Cycles {s:>5} spp: RMSE {e:.4f} in {seconds(t):.2f} s")
    if match is None and e <= e_ours:
        match = (s, seconds(t))
if match:
    print(f"  Cycles reaches DropletRender's error at {match[0]} spp, {match[1]:.2f} s: "
          f"{match[1] / t_ours:.1f}x DropletRender's time")
else:
    print("  Cycles did not reach DropletRender's error on the ladder (its error includes "
          "DropletRender's bias vs Cycles)")
EOF
