#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# DropletRender vs Blender Cycles. Not a ctest test: it prints figures for
# plugins/dropletrender/README.md.
#
#   scripts/compare_cycles.sh [BUILD_DIR] [OUT_DIR]
#
# Scenes (bench/dropletrender_bench.cpp --scene=a|b|c, rebuilt in Blender's
# frame by scripts/blender/render_droplet_scene.py):
#   (a) a water sphere in courtyard.exr (no sun);
#   (b) a resting cap on a diffuse plane, sun + courtyard.exr (SHRescale's split);
#   (c) a water hemisphere on a diffuse plane, sun + a uniform sky.
# Both renderers run with caustics on — the configuration users run — and the
# same scene. The sun's angular diameter is 5° in (b) and (c): Cycles' glass
# blocks shadow rays, so sunlight through the water reaches the plane only by
# paths that find the sun disc after a diffuse bounce, which converge in
# reasonable time only for a sun of a few degrees (Cycles' manifold next-event
# estimation, its other route, misses a third of that light on scene (c):
# see the README). The reference is Cycles at REF_SPP; figures, for
# DropletRender converged (256 spp) and at its default 16 spp: mean radiance
# per channel on the droplet's interior (M = 1) and on the plane (M = 0), and
# PSNR (sRGB, clamped to [0,1]). Time to equal error: RMSE (linear) against the
# reference of DropletRender at its defaults vs Cycles' spp ladder.
# REUSE=1 keeps Cycles renders already in OUT_DIR.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
out="${2:-$root/out/cycles}"
mkdir -p "$out"
bench="$build/bin/bench_dropletrender"
pano="$root/samples/panoramas/courtyard.exr"
REF_SPP="${REF_SPP:-8192}"
SPPS="${SPPS:-64 128 256 512 1024 2048}"
RES="${RES:-160x120}"
SUN="${SUN:-5}"
blender_render() {  # scene out spp seed -> render time
    if [ "${REUSE:-0}" = 1 ] && [ -f "$2" ]; then
        iinfo -v "$2" | sed -n 's/.*render_time: "\(.*\)"/\1/p'
        return
    fi
    local extra=()
    [ "$1" != a ] && extra=(--sun_angle "$SUN" --mnee 0)
    blender -b --factory-startup -P "$root/scripts/blender/render_droplet_scene.py" -- \
        --scene "$1" --mesh "$out/$1_mesh.txt" --pano "$pano" --out "$2" --spp "$3" \
        --seed "$4" --res "$RES" "${extra[@]}" >"$2.log" 2>&1
    iinfo -v "$2" | sed -n 's/.*render_time: "\(.*\)"/\1/p'
}
ours_render() {  # scene out spp -> seconds
    local extra=()
    [ "$1" != a ] && extra=(--sun-diameter="$SUN")
    "$bench" --scene="$1" --out="$2" --spp="$3" --res="$RES" --mesh-out="$out/$1_mesh.txt" \
        "${extra[@]}" | sed -n 's/.*: \([0-9.]*\) s,.*/\1/p'
}
echo "== DropletRender =="
for sc in a b c; do
    t=$(ours_render $sc "$out/${sc}_ours.exr" 16); echo "scene $sc, 16 spp (default): $t s"
    [ $sc = c ] && t_c=$t
    t=$(ours_render $sc "$out/${sc}_ours256.exr" 256); echo "scene $sc, 256 spp: $t s"
done
echo "== Cycles =="
for sc in a b c; do
    c=$(blender_render "$sc" "$out/${sc}_cycles_ref.exr" "$REF_SPP" 1); echo "scene $sc, $REF_SPP spp: $c"
done
ladder=""
for s in $SPPS; do
    t=$(blender_render c "$out/c_cycles_$s.exr" "$s" 2)
    ladder="$ladder $s:$t"
done
/usr/bin/python3 - "$out" "$t_c" "$ladder" "$REF_SPP" <<'PY'
import sys, numpy as np, OpenImageIO as oiio
out, t_ours, ladder = sys.argv[1], float(sys.argv[2]), sys.argv[3].split()
load = lambda n: oiio.ImageBuf(f"{out}/{n}.exr").get_pixels(oiio.FLOAT)[..., :3]
def srgb(x):
    x = np.clip(x, 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
def psnr(a, b, m):
    return 10 * np.log10(1.0 / ((srgb(a) - srgb(b)) ** 2)[m].mean())
def seconds(t):  # "00:01.66" or "01:02:03.4"
    return sum(float(p) * 60 ** i for i, p in enumerate(reversed(t.split(":"))))
fmt = lambda v: " ".join(f"{x:.4f}" for x in v)
for sc in "abc":
    for spp in ("256", ""):
        o, r = load(f"{sc}_ours{spp}"), load(f"{sc}_cycles_ref")
        M = oiio.ImageBuf(f"{out}/{sc}_ours_M.exr").get_pixels(oiio.FLOAT)[..., 0]
        inner, plane, every = M >= 0.999, M <= 0, np.ones_like(M, bool)
        line = (f"scene {sc}, ours {spp or '16'} spp: droplet interior ({inner.sum()} px) "
                f"ours/Cycles {fmt(o[inner].mean(0) / r[inner].mean(0))}")
        if plane.sum():
            line += f"; plane ({plane.sum()} px) {fmt(o[plane].mean(0) / r[plane].mean(0))}"
        line += f"; PSNR droplet {psnr(o, r, M > 0.5):.2f} dB, whole image {psnr(o, r, every):.2f} dB"
        print(line)
ref = load("c_cycles_ref")
rmse = lambda x: float(np.sqrt(((x - ref) ** 2).mean()))
e_ours = rmse(load("c_ours"))
print(f"scene c time to equal error: DropletRender 16 spp RMSE {e_ours:.5f} in {t_ours:.2f} s")
match, rows = None, []
for item in ladder:
    s, t = item.split(":", 1)
    e = rmse(load(f"c_cycles_{s}"))
    rows.append((int(s), e, seconds(t)))
    print(f"  Cycles {s:>5} spp: RMSE {e:.5f} in {seconds(t):.2f} s")
    if match is None and e <= e_ours:
        match = (s, seconds(t))
if match:
    print(f"  Cycles reaches DropletRender's error at {match[0]} spp, {match[1]:.2f} s: "
          f"{match[1] / t_ours:.1f}x DropletRender's time")
else:
    # The reference has noise of its own: RMSE(N)^2 = k^2/N + k^2/REF for Cycles at N
    # spp (independent seeds). Fit k on the ladder, take the reference's share out of
    # DropletRender's RMSE, and find the N whose noise k/sqrt(N) equals what remains;
    # Cycles' time grows linearly in N (fitted on the ladder).
    ref_spp = float(sys.argv[4])
    k2 = np.median([e * e / (1 / n + 1 / ref_spp) for n, e, _ in rows])
    own = e_ours ** 2 - k2 / ref_spp
    per_spp = np.median([t / n for n, _, t in rows])
    print(f"  Cycles did not reach DropletRender's error on the ladder: its reference's own noise "
          f"is RMSE {np.sqrt(k2 / ref_spp):.5f}")
    if own > 0:
        n_star = k2 / own
        print(f"  DropletRender's error without the reference's noise: {np.sqrt(own):.5f}; Cycles "
              f"needs ~{n_star:.0f} spp for it (noise 1/sqrt(spp) fitted on the ladder), "
              f"~{n_star * per_spp:.0f} s: ~{n_star * per_spp / t_ours:.0f}x DropletRender's time")
    else:
        print("  DropletRender's error is below the reference's own noise")
PY
