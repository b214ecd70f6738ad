#!/usr/bin/env bash
# A camera and meshes from a DCC, rendered by dfxtool where Blender renders them.
# scripts/blender/camera_mesh_scene.py builds a Z-up Blender scene (a camera
# turned in yaw, pitch and roll, an ellipsoid and an icosphere), renders the
# meshes' silhouette with Cycles (alpha of a transparent film, box filter of
# 1 px, 16 spp) and exports the meshes (glTF, +Y up; OBJ in Blender's own Z-up
# axes) and the camera (JSON). dfxtool places the proxy with camera=, reads each
# mesh file and renders; its coverage M must match Cycles' alpha.
# Oracle: Blender Cycles. Tolerance: silhouette IoU (alpha > 0.5) >= 0.99; at
# 160x120 the silhouettes hold ~3100 pixels and ~300 edge pixels, so one pixel
# in ten of the edge may flip by sampling noise (16 spp in both renderers) and
# OBJ's 6-digit vertices; a wrong axis, sign or field of view moves whole
# edges (the Z-up OBJ read without frame=zup is checked to fail).
source "$(dirname "$0")/lib.bash"
PY=/usr/bin/python3
if ! command -v blender >/dev/null 2>&1; then
  echo "SKIP: blender is not installed (Debian package blender; bash scripts/dfx.sh test installs it)," \
       "so the camera/mesh cross-check against Blender Cycles cannot run"
  exit 77
fi
SRC="${DFX_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}"
blender -b --factory-startup -noaudio -P "$SRC/scripts/blender/camera_mesh_scene.py" -- \
  --out "$WORK" --width 160 --height 120 --spp 16 > blender.log 2>&1 \
  || { echo "blender failed:"; tail -20 blender.log; exit 1; }
for f in silhouette.exr scene.glb scene_zup.obj camera.json; do
  [ -f "$f" ] || { echo "blender did not write $f"; tail -20 blender.log; exit 1; }
done

oiiotool --pattern constant:color=0.5,0.5,0.5 160x120 3 -d float -o photo.exr
oiiotool --pattern constant:color=0.5,0.5,0.5 160x120 3 --chnames albedo.R,albedo.G,albedo.B \
  -d float -o solve.exr
oiiotool --pattern constant:color=0.3,0.3,0.3 64x32 3 -d float -o env.exr
run_dfx -q photo.exr --proxy:shape=plane:depth=30:camera=camera.json -o proxy.exr
expect_rc 0 "proxy from Blender's camera"

RENDER=(--dropletrender:spp=16:esun=0,0,0:sundir=0,0,1:caustics=0:shadows=0)
iou() {  # iou REF.exr OURS.exr -> prints the IoU of alpha > 0.5
  "$PY" - "$1" "$2" <<'PYEOF'
import sys
import numpy as np
import OpenImageIO as oiio
def alpha(path):
    buf = oiio.ImageBuf(path)
    return buf.get_pixels(oiio.FLOAT)[..., buf.spec().channelnames.index("A")] > 0.5
a, b = alpha(sys.argv[1]), alpha(sys.argv[2])
print("%.4f" % ((a & b).sum() / max(1, (a | b).sum())))
PYEOF
}
check_iou() {  # check_iou LABEL M.exr MIN|-MAX
  local v
  v="$(iou silhouette.exr "$2")"
  echo "$1: silhouette IoU $v"
  if [ "${3:0:1}" = "-" ]; then
    "$PY" -c "import sys; sys.exit(0 if $v < ${3:1} else 1)" && pass || fail "$1: IoU $v, wanted < ${3:1}"
  else
    "$PY" -c "import sys; sys.exit(0 if $v >= $3 else 1)" && pass || fail "$1: IoU $v, wanted >= $3"
  fi
}

run_dfx -q photo.exr proxy.exr solve.exr env.exr -i:frame=zup scene_zup.obj "${RENDER[@]}" -o M_obj.exr
expect_rc 0 "render the Z-up OBJ"
check_iou "OBJ, frame=zup" M_obj.exr 0.99
run_dfx -q photo.exr proxy.exr solve.exr env.exr scene.glb "${RENDER[@]}" -o M_glb.exr
expect_rc 0 "render the glTF"
check_iou "glTF (+Y up)" M_glb.exr 0.99
# The control: the same OBJ taken as +Y up lands elsewhere.
run_dfx -q photo.exr proxy.exr solve.exr env.exr scene_zup.obj "${RENDER[@]}" -o M_wrong.exr
expect_rc 0 "render the Z-up OBJ as +Y up"
check_iou "OBJ without frame=zup (control)" M_wrong.exr -0.5
finish
