#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# The droplet-geometry chain on the sample photo, from the command line:
#   photo --proxy ... --label proxy  proxy strokes --heightfield --resting
#   proxy --hanging placements.json --smooth --label drops -o drops.obj -o drops.ply
# Checks: exit 0, the height field layout and metadata, one object per droplet
# (44 resting + 5 hanging) in the OBJ, every object closed and consistently
# oriented (each directed edge once, its reverse once; checked by a small
# independent parser), PLY header counts equal to the OBJ's.
#   bash tests/cli/heightfield_leaf_chain.sh path/to/dfxtool
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
SRC=${DFX_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$DFXTOOL" -v --threads 2 "$SRC/samples/photo/leaf.jpg" $(cat "$SRC/samples/photo/leaf_proxy.txt") --label proxy \
    proxy "$SRC/samples/photo/leaf_droplets.png" --heightfield -o "$TMP/hf.exr" --resting \
    proxy --hanging "$SRC/samples/photo/leaf_hanging.json" \
    --smooth:level=1 --label drops -o "$TMP/drops.obj" -o "$TMP/drops.ply" > "$TMP/out.txt" 2>&1 \
    || { cat "$TMP/out.txt"; fail "chain exited non-zero"; }
grep -q -- "--smooth : level 1 Loop: 49 meshes" "$TMP/out.txt" || { cat "$TMP/out.txt"; fail "expected 49 meshes"; }
grep -q "volume change" "$TMP/out.txt" || fail "no volume change reported"
iinfo -v "$TMP/hf.exr" | grep "channel list" | grep -q "height, label" || { iinfo -v "$TMP/hf.exr"; fail "height field channels"; }
iinfo -v "$TMP/hf.exr" | grep -q 'dfx:height_units: "pixels"' || fail "dfx:height_units metadata"
[ "$(grep -c '^o ' "$TMP/drops.obj")" = 49 ] || fail "OBJ object count"
/usr/bin/python3 - "$TMP/drops.obj" "$TMP/drops.ply" <<'PY' || fail "mesh check"
import collections, sys
objs, verts, faces = [], 0, 0
for line in open(sys.argv[1]):
    t = line.split()
    if not t: continue
    if t[0] == "o": objs.append([])
    elif t[0] == "v": verts += 1
    elif t[0] == "f":
        objs[-1].append([int(x.split("/")[0]) for x in t[1:4]]); faces += 1
for k, tris in enumerate(objs):
    directed = collections.Counter()
    for a, b, c in tris:
        for e in ((a, b), (b, c), (c, a)): directed[e] += 1
    for (a, b), n in directed.items():
        if n != 1 or directed.get((b, a), 0) != 1:
            sys.exit(f"object {k}: edge {a}-{b} is not shared by exactly two faces in opposite directions")
head = open(sys.argv[2], "rb").read(600).decode("ascii", "replace")
nv = int(head.split("element vertex ")[1].split()[0]); nf = int(head.split("element face ")[1].split()[0])
if (nv, nf) != (verts, faces):
    sys.exit(f"PLY counts {nv},{nf} differ from OBJ {verts},{faces}")
PY
echo "ok"
