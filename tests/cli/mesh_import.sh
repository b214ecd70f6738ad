#!/usr/bin/env bash
# Meshes and cameras from other tools through dfxtool (issue 14).
# Oracles: closed forms worked here — a unit cube written as OBJ, PLY and its
# Z-up turn (x, y, z) -> (x, z, -y); a camera pose yaw 30, pitch 10, roll 0 at
# (1, 2, 3) in a Y-up world, whose droplets must be those made on the unposed
# proxy moved by [R_y(30) | (1, 2, 3)]; bad files refused naming the file.
source "$(dirname "$0")/lib.bash"
PY=/usr/bin/python3

cat > cube.obj <<'OBJ'
o cube
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
OBJ
run_dfx -i:frame=zup cube.obj -o cube_zup.obj
expect_rc 0 "read a Z-up OBJ and export it"
# Every vertex (x, y, z) of the file becomes (x, z, -y).
"$PY" - <<'PYEOF' && pass || fail "frame=zup turn"
import numpy as np
v = np.array([[float(w) for w in l.split()[1:]] for l in open("cube_zup.obj") if l.startswith("v ")])
src = np.array([[float(w) for w in l.split()[1:]] for l in open("cube.obj") if l.startswith("v ")])
want = np.stack([src[:, 0], src[:, 2], -src[:, 1]], axis=1)
assert len(v) == 8 and sorted(map(tuple, v)) == sorted(map(tuple, want)), v
PYEOF
run_dfx cube.obj -o cube.ply
expect_rc 0 "OBJ to PLY"
run_dfx cube.ply --smooth:level=1 -o cube_smooth.obj
expect_rc 0 "a PLY as a mesh list for --smooth"

# Bad files: named, why, exit 1, no output.
sed 's/^f 1 4 3 2$//' cube.obj > open.obj
run_dfx open.obj -o out.obj
expect_rc 1 "open mesh"; expect_out "cannot read 'open.obj': mesh 'cube': not a closed" "open mesh message"
expect_no_file out.obj "open mesh"
awk '/^f/ {printf "f %s %s %s %s\n", $5, $4, $3, $2; next} {print}' cube.obj > inverted.obj
run_dfx inverted.obj -o out.obj
expect_rc 1 "inverted mesh"; expect_out "'inverted.obj': mesh 'cube': the faces point inwards" "inverted message"
sed 's/^v 1 1 1$/v nan 1 1/' cube.obj > nan.obj
run_dfx nan.obj -o out.obj
expect_rc 1 "NaN vertex"; expect_out "cannot read 'nan.obj'" "NaN message names the file"
printf 'glTF garbage' > broken.glb
run_dfx broken.glb -o out.obj
expect_rc 1 "broken glb"; expect_out "cannot read 'broken.glb'" "broken glb message"
run_dfx -i:frame=up cube.obj -o out.obj
expect_rc 1 "frame=up"; expect_out "frame=up is not yup or zup" "frame=up message"
oiiotool --pattern constant:color=0.5,0.5,0.5 96x64 3 -d uint8 -o photo.png
run_dfx -i:frame=zup photo.png -o out.png
expect_rc 1 "frame= on an image"; expect_out "frame= applies to mesh files" "frame on image message"
run_dfx cube.obj -o out.glb
expect_rc 1 "write glb"; expect_out "write it to .obj or .ply" "write glb message"

# A camera pose in a Y-up world: yaw 30, pitch 10, roll 0, at (1, 2, 3).
"$PY" - <<'PYEOF'
import json, math
y, p = math.radians(30), math.radians(10)
Ry = [[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]]
Rp = [[1, 0, 0], [0, math.cos(p), -math.sin(p)], [0, math.sin(p), math.cos(p)]]
R = [[sum(Ry[i][k] * Rp[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
t = [1, 2, 3]
m = [R[i] + [t[i]] for i in range(3)] + [[0, 0, 0, 1]]
json.dump({"up": "y", "world_from_camera": m, "hfov_degrees": 50}, open("cam.json", "w"))
print(",".join("%.17g" % x for row in m for x in row), file=open("cam.txt", "w"))
PYEOF
PLACE="48,30,6"
run_dfx photo.png --proxy:shape=plane:depth=0.4:tilt=40:camera=cam.json --hanging:attach=surface "$PLACE" -o posed.obj
expect_rc 0 "hanging on a posed proxy"
run_dfx photo.png --proxy:shape=plane:depth=0.4:tilt=40:hfov=50:world_from_camera="$(cat cam.txt)" --hanging:attach=surface "$PLACE" -o posed_matrix.obj
expect_rc 0 "hanging on a proxy posed by world_from_camera="
"$PY" - <<'PYEOF' && pass || fail "camera= and world_from_camera= disagree"
import numpy as np
def verts(path):
    return np.array([[float(w) for w in l.split()[1:]] for l in open(path) if l.startswith("v ")])
a, b = verts("posed.obj"), verts("posed_matrix.obj")
# The same pose, once from JSON and once as 16 parameter numbers (rounded
# differently on the way): the same droplets to float round-off.
assert a.shape == b.shape and np.abs(a - b).max() < 1e-6, np.abs(a - b).max()
PYEOF
run_dfx photo.png --proxy:shape=plane:depth=0.4:tilt=40:hfov=50:pitch=10:roll=0 --hanging:attach=surface "$PLACE" -o plain.obj
expect_rc 0 "hanging on the unposed proxy"
"$PY" - <<'PYEOF' && pass || fail "posed droplets are the unposed ones moved into the scene"
import math
import numpy as np
def verts(path):
    return np.array([[float(w) for w in l.split()[1:]] for l in open(path) if l.startswith("v ")])
posed, plain = verts("posed.obj"), verts("plain.obj")
y = math.radians(30)
Ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
want = plain @ Ry.T + np.array([1, 2, 3])
assert posed.shape == want.shape and len(posed) > 10
err = np.abs(posed - want).max()
assert err < 1e-5, err   # float32 positions of size ~3 m: a few ulp
PYEOF
# The droplets made on the posed proxy render the same through a home-made proxy: the
# built-in one stripped of every dfx: attribute and given back only what docs/design.md §2
# lists, with oiiotool (independent of dfxtool's metadata writer).
oiiotool --pattern constant:color=0.5,0.5,0.5 96x64 3 --chnames albedo.R,albedo.G,albedo.B -d float -o solve.exr
oiiotool --pattern constant:color=0.3,0.3,0.3 32x16 3 -d float -o env.exr
run_dfx photo.png --proxy:shape=plane:depth=0.4:tilt=40:camera=cam.json -o proxy.exr
expect_rc 0 "posed proxy"
oiiotool proxy.exr --eraseattrib "dfx:.*" --attrib:type=float dfx:hfov 50 --attrib:type=float dfx:pitch 10 \
  --attrib:type=float dfx:roll 0 --attrib dfx:world_from_camera "$(cat cam.txt)" -o homemade.exr
RENDER=(--dropletrender:spp=4:esun=1,1,1:sundir=0,1,0:caustics=0)
run_dfx -q photo.png proxy.exr solve.exr env.exr posed.obj "${RENDER[@]}" -o M_builtin.exr
expect_rc 0 "render through the built-in proxy"
run_dfx -q photo.png homemade.exr solve.exr env.exr posed.obj "${RENDER[@]}" -o M_homemade.exr
expect_rc 0 "render through the home-made proxy"
MAXM="$(oiiotool M_builtin.exr --printstats | awk '/Stats Max/ {print $3}')"
awk "BEGIN { exit !(${MAXM:-0} > 0.99) }" && pass || fail "the droplet covers no pixel (max M ${MAXM:-?})"
oiiotool M_builtin.exr M_homemade.exr --diff --fail 1e-4 > diff.txt 2>&1 && pass \
  || { fail "home-made proxy renders differently"; cat diff.txt; }
oiiotool proxy.exr --eraseattrib "dfx:.*" -o bare.exr
run_dfx photo.png bare.exr solve.exr env.exr posed.obj "${RENDER[@]}" -o M_bare.exr
expect_rc 1 "proxy without camera metadata"; expect_out "no camera metadata" "bare proxy message"

run_dfx photo.png --proxy:shape=plane:camera=cam.json:pitch=5 -o p.exr
expect_rc 1 "pitch= with camera="; expect_out "pitch= and roll= cannot be given with a camera pose" "pitch conflict message"
expect_no_file p.exr "pitch conflict"
printf '{"up": "y", "world_from_camera": [[2,0,0,0],[0,2,0,0],[0,0,2,0],[0,0,0,1]], "hfov_degrees": 50}' > scaled.json
run_dfx photo.png --proxy:camera=scaled.json -o p.exr
expect_rc 1 "scaled camera"; expect_out "camera file 'scaled.json': world_from_camera's 3x3 part is not a rotation" "scaled message"
printf '{"up": "y", "world_from_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], "lens_mm": 50, "shift_x": 0.2}' > shift.json
run_dfx photo.png --proxy:camera=shift.json -o p.exr
expect_rc 1 "shifted lens"; expect_out "a shifted lens" "shift message"
finish
