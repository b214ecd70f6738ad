#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Windows and colour tags through every operator (issue 14). The photo is an
# overscan plate made by oiiotool: a 72x56 data window at -4,-4 around a 64x48
# display window, tagged only by AP1 `chromaticities` (so it is ACEScg). Every
# operator runs on it, in the README's chain plus dofestimate, grain,
# glasstemplate, proxymask, proxymerge and photoenv; each image output must keep the photo's data and display
# windows (iinfo, as oiiotool prints them) and carry the right colour tag:
# colour outputs ACEScg (colorInteropID lin_ap1_scene and the AP1
# chromaticities), data outputs "data".
# Oracle for the camera, a closed form: a plane facing the camera at depth d,
# hfov 40° on the 64-pixel display window (f = 32 / tan 20° px), has at display
# pixel (0, 0) (buffer pixel (4, 4)) P = ((0.5 − 32)·d/f, (24 − 0.5)·d/f, −d);
# built on the data window (f = 36 / tan 20°, centre 36) it would be
# ((4.5 − 36)·d/f', …), 11 % off.
source "$(dirname "$0")/lib.bash"

AP1=0.713,0.293,0.165,0.830,0.128,0.044,0.32168,0.33767
WIN="--origin -4-4 --fullsize 64x48+0+0"
oiiotool --pattern checker:width=8:height=8:color1=0.18,0.2,0.12:color2=0.3,0.35,0.2 72x56 3 $WIN \
  --attrib:type=float[8] chromaticities "$AP1" -d float -o photo.exr
# Strokes (data): material 1 everywhere, droplets: two discs, same windows.
oiiotool --pattern constant:color=0.00392157 72x56 1 $WIN -d float -o materials.exr
oiiotool --pattern constant:color=0 72x56 1 --fill:color=1 6x6+30+24 --fill:color=1 5x5+12+10 \
  $WIN -d float -o droplets.exr
oiiotool --pattern constant:color=0.3,0.35,0.45 64x32 3 -d float -o env.exr
oiiotool --pattern constant:color=1 72x56 1 --fill:color=0.5 20x20+10+10 --fill:color=0 10x10+40+20 \
  $WIN -d float -o template.exr
cat > hanging.json <<'EOF'
{"droplets": [{"x": 20, "y": 20, "radius": 3}]}
EOF

run_dfx -q --runstats photo.exr --label photo --proxy:shape=plane:hfov=40:depth=0.5 --label proxy -o proxy.exr \
  photo proxy materials.exr --strokesolve:sundir=0,0.6,0.8:gauge=region:known_albedo=0.3,0.5,0.2 \
  --label solve -o solve.exr \
  proxy solve env.exr --shrescale --label env -o env_out.exr \
  proxy droplets.exr --heightfield -o heightfield.exr --resting \
  proxy --hanging:attach=surface hanging.json --smooth:level=1 --label drops \
  photo proxy solve env drops --dropletrender:spp=1:photons=0 -o M.exr --label M --pop \
  -o I_naug.exr --label naug --pop -o I_aug.exr --label aug --pop -o I.exr --label I --pop \
  I aug naug M --diffcomp -o final.exr --label final \
  photo proxy --dofestimate:focus=0.5:aperture=0.001 -o lens.exr --pop \
  photo final M --grain -o grain.exr --pop \
  template.exr photo --glasstemplate:radius=1,2 -o glass_passes.exr --pop -o glass_final.exr \
  photo --proxy:shape=sphere:hfov=40:depth=0.4:radius=12 droplets.exr --proxymask --label ball \
  proxy ball --proxymerge -o merged.exr --pop \
  photo proxy --photoenv:width=64 -o photoenv.exr
expect_rc 0 "the chain on an overscan ACEScg photo"

window() { # window FILE: its data and display windows as iinfo prints them
  iinfo -v "$1" | grep -E "^    (pixel data origin|full/display size|full/display origin):" | tr '\n' ';'
}
attr() { iinfo -v "$1" | sed -n "s/^    $2: //p" | head -1; }
want=$(window photo.exr)
[ "$want" = "    pixel data origin: x=-4, y=-4;    full/display size: 64 x 48;    full/display origin: 0, 0;" ] \
  && pass || fail "the test photo's windows: $want"
for f in proxy solve heightfield M I I_aug I_naug final lens grain glass_passes glass_final merged; do
  [ "$(window $f.exr)" = "$want" ] && pass || fail "$f.exr windows: '$(window $f.exr)', wanted '$want'"
done
for f in I I_aug I_naug final grain glass_final photoenv; do
  [ "$(attr $f.exr colorInteropID)" = '"lin_ap1_scene"' ] && pass \
    || fail "$f.exr colour tag: $(attr $f.exr colorInteropID)"
  [ "$(attr $f.exr chromaticities)" = "$(attr photo.exr chromaticities)" ] && pass \
    || fail "$f.exr chromaticities: $(attr $f.exr chromaticities)"
done
for f in proxy solve heightfield M lens glass_passes merged; do
  [ "$(attr $f.exr colorInteropID)" = '"data"' ] && pass || fail "$f.exr is not tagged data"
done
# The panoramas keep their own (default) windows.
[ "$(window env_out.exr)" = "" ] && pass || fail "env_out.exr windows: $(window env_out.exr)"
[ "$(window photoenv.exr)" = "" ] && pass || fail "photoenv.exr windows: $(window photoenv.exr)"
# The identity: no droplets change nothing, so I = the photo, bit for bit.
check_same() { idiff -fail 0 -failpercent 0 "$1" "$2" > same.log 2>&1 && pass || { fail "$3"; cat same.log; }; }
check_same photo.exr I.exr "I is not the photo"

# The camera is the display window's: P at display pixel (0, 0) in closed form.
p=$(oiiotool proxy.exr --cut 1x1+0+0 --ch P.X,P.Y,P.Z --printstats | sed -n 's/.*Stats Avg: //p' | head -1)
/usr/bin/python3 - "$p" <<'EOF' && pass || fail "proxy P at display pixel (0,0): $p"
import math, sys
v = [float(x) for x in sys.argv[1].split()[:3]]
d, f = 0.5, 32 / math.tan(math.radians(20))
want = [(0.5 - 32) * d / f, (24 - 0.5) * d / f, -d]
sys.exit(0 if all(abs(a - b) < 1e-5 for a, b in zip(v, want)) else 1)
EOF
finish
