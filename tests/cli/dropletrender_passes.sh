#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: DropletRender's passes rebuild the final with oiiotool alone.
#   photo proxy solve env drops --dropletrender:passes=passes.exr --diffcomp -o final.exr
# on a small scene (96x72 plane, three resting droplets from box strokes, 4 spp;
# a solve whose albedo does not reproduce the photo, so I_naug != photo and the
# delta layer is needed). Oracle: oiiotool computes
#   droplets over (photo * relight + delta)
# from the pass EXR and idiff compares it with the final: within 1e-4 (max abs),
# pinhole and thin lens. Also: -d half / --compression piz reach the passes (half
# layers, the id kept float), the passes carry the final's colour tags and the
# photo's metadata, the id layer holds the ids dfx:droplet_ids lists, alpha=1 on
# --diffcomp gives the final A = droplets.A, passes without droplets are the
# identity, and bad passes= names fail with no output left behind.
set -eu
DFX="$1"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

W=96 H=72
oiiotool --pattern fill:topleft=0.2,0.3,0.1:topright=0.4,0.5,0.2:bottomleft=0.1,0.2,0.05:bottomright=0.3,0.1,0.2 ${W}x${H} 3 \
    --attrib Artist "passes test plate" -d float -o "$T/photo.exr"
oiiotool --pattern constant:color=0.3,0.4,0.2,0,0 ${W}x${H} 5 \
    --chnames albedo.R,albedo.G,albedo.B,specular.k,stroke.mask \
    --attrib:type=float[3] dfx:Esun "3,2.8,2.5" --attrib:type=float[3] dfx:sundir "-0.3,0.9,0.3" \
    --attrib:type=float[3] dfx:Lenv "0.2,0.25,0.35" -d float -o "$T/solve.exr"
oiiotool --pattern constant:color=0.2,0.25,0.35 64x32 3 -d float -o "$T/env.exr"
oiiotool --pattern constant:color=0 ${W}x${H} 3 --box:color=1,1,1:fill=1 20,20,34,32 \
    --box:color=1,1,1:fill=1 50,36,70,52 --box:color=1,1,1:fill=1 36,50,44,58 -d uint8 -o "$T/strokes.png"

# render [DFX ARGS...] -- [DROPLETRENDER MODIFIERS]: the chain into $T/final.exr, $T/passes.exr
render() {
    local pre=() mods=""
    while [ "$1" != "--" ]; do pre+=("$1"); shift; done
    shift
    mods="${1:-}"
    "$DFX" -q "${pre[@]}" "$T/photo.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
        proxy "$T/strokes.png" --heightfield --resting --label drops \
        photo proxy "$T/solve.exr" "$T/env.exr" drops \
        "--dropletrender:spp=4:passes=$T/passes.exr$mods" --diffcomp -o "$T/final.exr" \
        || fail "chain exited non-zero ($mods)"
    iinfo -v "$T/passes.exr" > "$T/passes.txt"
}

# The oracle: droplets over (photo * relight + delta), by oiiotool alone.
rebuild() {  # rebuild OUT
    oiiotool "$T/photo.exr" "$T/passes.exr" --ch relight.R,relight.G,relight.B --chnames R,G,B --mul \
        "$T/passes.exr" --ch delta.R,delta.G,delta.B --chnames R,G,B --add --ch R,G,B,A=1.0 \
        "$T/passes.exr" --ch droplets.R,droplets.G,droplets.B,droplets.A --chnames R,G,B,A \
        --swap --over --ch R,G,B -d float -o "$1"
}
check_rebuild() {  # check_rebuild LABEL
    rebuild "$T/rebuilt.exr"
    idiff -v -fail 1e-4 -failpercent 0 -warn 1e-5 -warnpercent 100 "$T/final.exr" "$T/rebuilt.exr" \
        > "$T/idiff.txt" || { cat "$T/idiff.txt"; fail "$1: the passes do not rebuild the final within 1e-4"; }
    local max over
    max=$(grep -E 'Max error' "$T/idiff.txt" | sed 's/ *@.*//; s/.*= *//') || max=0
    over=$(grep -E 'over 1e-05' "$T/idiff.txt" | sed 's/^ *//; s/ over.*//') || over="0 pixels"
    echo "$1: rebuild max abs error ${max:-0}, $over of $((W * H)) over 1e-5"
}

# 1. Pinhole, the host's defaults (float, zip).
render --
check_rebuild "pinhole"
grep -q "float openexr" "$T/passes.txt" || fail "default passes are not float"
grep -q 'compression: "zip"' "$T/passes.txt" || fail "default passes are not zip"
# Some pixels must be partly covered, some shadowed, or the test proves little.
oiiotool "$T/passes.exr" --ch droplets.A --printstats | grep -q "Stats Max: 1.0" || fail "no covered pixel"
oiiotool "$T/passes.exr" --ch relight.G --printstats | grep "Stats Min" | awk '{ exit !($3 < 0.5) }' \
    || fail "no shadow in relight"

# 2. The colour tags of the final and the plate's metadata.
iinfo -v "$T/final.exr" > "$T/final.txt"
for tag in colorInteropID chromaticities dfx:ColorSpace oiio:ColorSpace; do
    want=$(grep " $tag:" "$T/final.txt") || fail "final lacks $tag"
    grep -qxF -- "$want" "$T/passes.txt" || fail "passes lack the final's $tag ($want)"
done
grep -q 'Artist: "passes test plate"' "$T/passes.txt" || fail "passes lack the photo's metadata"

# 3. The id layer: integers, each listed in dfx:droplet_ids with its mesh.
/usr/bin/python3 - "$T/passes.txt" <<'PY' || fail "id layer"
import json, sys
line = next(l for l in open(sys.argv[1]) if "dfx:droplet_ids:" in l)
ids = json.loads(json.loads(line.split("dfx:droplet_ids:", 1)[1].strip()))
assert [(d["id"], d["mesh"]) for d in ids] == [(1, 0), (2, 1), (3, 2)], ids
PY
id_values() {  # the distinct values of the id channel, as "1 2 3 "
    oiiotool "$T/passes.exr" --ch id -o "$T/id.exr"
    oiiotool --dumpdata:empty=0 "$T/id.exr" | awk '/^ *Pixel/ { print $NF + 0 }' | sort -un | tr '\n' ' '
}
vals=$(id_values)
[ "$vals" = "1 2 3 " ] || fail "id values are '$vals', want '1 2 3 '"

# 4. A thin lens: the rebuild holds through the lens too.
render -- ":aperture=0.003:focus=0.25"
check_rebuild "thin lens"

# 5. -d half --compression piz reach the passes; the id stays float.
render -d half --compression piz --
grep "channel list" "$T/passes.txt" | grep -q "droplets.A (half)" || fail "-d half did not reach the passes"
grep "channel list" "$T/passes.txt" | grep -q "id (float)" || fail "the id is not float in a half file"
grep -q 'compression: "piz"' "$T/passes.txt" || fail "--compression piz did not reach the passes"
vals=$(id_values)
[ "$vals" = "1 2 3 " ] || fail "half file: id values are '$vals'"

# 6. --diffcomp:alpha=1: the final's A is the droplets' coverage.
"$DFX" -q "$T/photo.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
    proxy "$T/strokes.png" --heightfield --resting --label drops \
    photo proxy "$T/solve.exr" "$T/env.exr" drops "--dropletrender:spp=4:passes=$T/passes.exr" \
    --diffcomp:alpha=1 -o "$T/final_a.exr" || fail "alpha=1 chain"
iinfo -v "$T/final_a.exr" | grep "channel list" | grep -q "R, G, B, A" || fail "alpha=1: no A channel"
oiiotool "$T/final_a.exr" --ch A -o "$T/a.exr"
oiiotool "$T/passes.exr" --ch droplets.A --chnames A -o "$T/m.exr"
idiff -fail 0 "$T/a.exr" "$T/m.exr" > /dev/null || fail "alpha=1: A differs from droplets.A"

# 7. No droplets: the passes say nothing changed, and still rebuild the final (the photo).
"$DFX" -q "$T/photo.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
    photo proxy "$T/solve.exr" "$T/env.exr" "--dropletrender:passes=$T/passes.exr" --diffcomp \
    -o "$T/final.exr" || fail "identity chain"
check_rebuild "identity"
oiiotool "$T/passes.exr" --ch relight.R,relight.G,relight.B --printstats | grep -q "Stats Min: 1.000000 1.000000 1.000000" \
    || fail "identity relight is not 1"

# 8. Bad passes= names: an error naming it, and nothing written (not the final either).
rm -f "$T/final.exr" "$T/passes.exr"
expect_error() {  # expect_error NAME PATTERN PASSES
    if "$DFX" "$T/photo.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
        proxy "$T/strokes.png" --heightfield --resting --label drops \
        photo proxy "$T/solve.exr" "$T/env.exr" drops "--dropletrender:spp=1:passes=$3" --diffcomp \
        -o "$T/final.exr" 2> "$T/err"; then fail "$1: accepted"; fi
    grep -q "ERROR: --dropletrender" "$T/err" && grep -q "$2" "$T/err" || { cat "$T/err"; fail "$1: message"; }
    [ ! -e "$T/final.exr" ] || fail "$1: final.exr left behind"
    ! ls "$T" | grep -q dfxtmp || fail "$1: temporary file left behind"
}
expect_error "png passes" "give an .exr file name" "$T/passes.png"
expect_error "missing folder" "does not exist" "$T/no/such/passes.exr"
echo "dropletrender_passes: ok"
