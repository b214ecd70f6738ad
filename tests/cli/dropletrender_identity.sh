#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: photo proxy solve env --dropletrender --diffcomp with no droplet meshes on
# the stack is the identity: the final EXR equals the photo bit for bit
# (oracle: idiff with zero tolerance). Bad input: spp=0, a solve without
# dfx:Esun, a solve of the wrong size: clear errors, no output file.
set -eu
DFX="$1"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

oiiotool --pattern fill:topleft=0.2,0.3,0.1:topright=0.4,0.5,0.2:bottomleft=0.1,0.2,0.05:bottomright=0.3,0.1,0.2 64x48 3 \
    -d float -o "$T/photo.exr"
oiiotool --pattern constant:color=0.3,0.4,0.2,0,0 64x48 5 \
    --chnames albedo.R,albedo.G,albedo.B,specular.k,stroke.mask \
    --attrib dfx:Esun "3 2.8 2.5" --attrib dfx:sundir "-0.3 0.9 0.3" -d float -o "$T/solve.exr"
oiiotool --pattern constant:color=0.2,0.25,0.35 64x32 3 -d float -o "$T/env.exr"

"$DFX" "$T/photo.exr" --label photo --proxy:shape=plane:depth=0.3 --label proxy \
    photo proxy "$T/solve.exr" "$T/env.exr" --dropletrender --diffcomp -o "$T/final.exr"
idiff -fail 0 -failpercent 0 "$T/photo.exr" "$T/final.exr" >/dev/null \
    || { echo "identity chain changed the photo"; idiff "$T/photo.exr" "$T/final.exr"; exit 1; }

"$DFX" --help-op dropletrender | grep -q "spp" || { echo "--help-op lacks spp"; exit 1; }

expect_error() {  # name pattern args...
    local name="$1" pattern="$2"; shift 2
    if "$DFX" "$@" 2>"$T/err"; then echo "$name: accepted"; exit 1; fi
    grep -q "ERROR: --dropletrender" "$T/err" && grep -q "$pattern" "$T/err" \
        || { echo "$name:"; cat "$T/err"; exit 1; }
    [ ! -e "$T/out.exr" ] || { echo "$name: partial output left behind"; exit 1; }
}
expect_error "spp=0" "spp" "$T/photo.exr" --label photo --proxy:shape=plane --label proxy \
    photo proxy "$T/solve.exr" "$T/env.exr" --dropletrender:spp=0 -o "$T/out.exr"
oiiotool "$T/solve.exr" --eraseattrib dfx:Esun -o "$T/nosun.exr"
expect_error "no Esun" "dfx:Esun" "$T/photo.exr" --label photo --proxy:shape=plane --label proxy \
    photo proxy "$T/nosun.exr" "$T/env.exr" --dropletrender -o "$T/out.exr"
oiiotool "$T/solve.exr" --resize 32x24 -o "$T/small.exr"
expect_error "size" "solve is 32x24" "$T/photo.exr" --label photo --proxy:shape=plane --label proxy \
    photo proxy "$T/small.exr" "$T/env.exr" --dropletrender -o "$T/out.exr"
echo "dropletrender_identity: ok"
