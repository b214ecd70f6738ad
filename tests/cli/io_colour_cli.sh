#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Getting images in and out of a pipeline (issue 14): colour tags and the
# oiiotool-compatible commands. Every input is made by oiiotool; the oracles are
# oiiotool 2.4 doing the same thing (idiff, iinfo) or a closed form:
#  - an EXR whose only tag is AP1 `chromaticities` is ACEScg: converting it to
#    lin_rec709 equals oiiotool --colorconvert acescg lin_rec709; a copy keeps
#    the chromaticities bit for bit; AP0 / Rec.709 chromaticities name
#    aces2065_1 / lin_rec709; primaries no space has (P3) warn and pass through;
#  - integer TIFF / PNG: linear 0.5 is written as the sRGB code 0.735357
#    (IEC 61966-2-1) and reads back as 0.5 through dfxtool and through oiiotool;
#  - a studio-style config whose space "Linear" has no interop id writes no
#    colorInteropID (and Rec.709 chromaticities, from its matrix to XYZ);
#  - --no-clobber is positional, -o:compression=dwaa:100 keeps the level,
#    -d R=half / uint10 / uint12, --ch, --colorconvert, --attrib, --info,
#    --subimage, tiles kept on copy, Software / Exif:ImageHistory: as oiiotool.
source "$(dirname "$0")/lib.bash"
OIIO="oiiotool --colorconfig $CFG"

check() { # check LABEL COMMAND...: passes when the command succeeds
  local label="$1"; shift
  if "$@" > check.log 2>&1; then pass; else fail "$label"; cat check.log; fi
}
same() { # same LABEL A B: idiff with zero tolerance
  check "$1" idiff -fail 0 -failpercent 0 "$2" "$3"
}
near() { # near LABEL A B TOL
  check "$1" idiff -fail "$4" -failpercent 0 "$2" "$3"
}
attr() { # attr FILE NAME: the attribute's value as iinfo -v prints it
  iinfo -v "$1" | sed -n "s/^    $2: //p" | head -1
}
avg() { # avg FILE: oiiotool's channel averages, integer codes as fractions of the maximum
  oiiotool "$1" --printstats | sed -n 's/.*Stats Avg: //p' | head -1 \
    | awk '{ if ($(NF-1) == "(of") { m = $NF + 0; for (i = 1; i < NF - 1; ++i) printf "%.7f ", $i / m; print "x" } else print }'
}
srgb_round_trip() { # srgb_round_trip LINEAR MAX: the sRGB code of LINEAR in MAX steps, and its decode
  /usr/bin/python3 -c "import sys
l, m = float(sys.argv[1]), int(sys.argv[2])
enc = lambda x: 12.92 * x if x <= 0.0031308 else 1.055 * x ** (1 / 2.4) - 0.055
dec = lambda v: v / 12.92 if v <= 0.04045 else ((v + 0.055) / 1.055) ** 2.4
code = round(enc(l) * m) / m
print(f'{code:.7f} {dec(code):.7f}')" "$1" "$2"
}
close_to() { # close_to LABEL VALUES WANT TOL: every value within TOL of WANT
  if /usr/bin/python3 -c "import sys; v=[float(x) for x in sys.argv[1].split()[:-1]]; \
sys.exit(0 if v and all(abs(x-float(sys.argv[2]))<=float(sys.argv[3]) for x in v) else 1)" \
      "$2" "$3" "$4"; then pass; else fail "$1: '$2' is not $3 ± $4"; fi
}

AP1=0.713,0.293,0.165,0.830,0.128,0.044,0.32168,0.33767
AP0=0.7347,0.2653,0.0,1.0,0.0001,-0.077,0.32168,0.33767
R709=0.64,0.33,0.30,0.60,0.15,0.06,0.3127,0.3290
P3=0.680,0.320,0.265,0.690,0.150,0.060,0.3127,0.3290
oiiotool --pattern fill:topleft=0.1,0.2,0.3:topright=0.9,0.5,0.2:bottomleft=0.3,0.8,0.1:bottomright=0.05,0.1,0.7 \
  32x16 3 -d float -o plain.exr
for k in AP1 AP0 R709 P3; do
  oiiotool plain.exr --attrib:type=float[8] chromaticities "${!k}" -d float -o "$k.exr"
done

# 1. Chromaticities identify the space.
run_dfx AP1.exr --tocolorspace lin_rec709 -o ap1_lin.exr
expect_rc 0 "AP1 to lin_rec709"
$OIIO AP1.exr --colorconvert acescg lin_rec709 -d float -o ap1_lin_oiio.exr
near "AP1 chromaticities read as ACEScg (oiiotool --colorconvert acescg)" ap1_lin.exr ap1_lin_oiio.exr 1e-6
run_dfx AP1.exr -o ap1_copy.exr
[ "$(attr ap1_copy.exr chromaticities)" = "$(attr AP1.exr chromaticities)" ] && pass \
  || fail "copy changed chromaticities: $(attr ap1_copy.exr chromaticities)"
[ "$(attr ap1_copy.exr colorInteropID)" = '"lin_ap1_scene"' ] && pass || fail "AP1 copy interop id"
same "a copy keeps the pixels" AP1.exr ap1_copy.exr
run_dfx AP0.exr -o ap0_copy.exr
[ "$(attr ap0_copy.exr dfx:ColorSpace)" = '"aces2065_1"' ] && pass || fail "AP0 not aces2065_1"
run_dfx R709.exr -o r709_copy.exr
[ "$(attr r709_copy.exr dfx:ColorSpace)" = '"lin_rec709"' ] && pass || fail "Rec.709 not lin_rec709"
run_dfx P3.exr -o p3_copy.exr
expect_rc 0 "P3 pass-through"; expect_out "match no linear colour space" "P3 warning"
expect_out "P3.exr" "P3 warning names the file"
[ "$(attr p3_copy.exr chromaticities)" = "$(attr P3.exr chromaticities)" ] && pass \
  || fail "P3 chromaticities not kept on pass-through"
# A conversion drops the old primaries and writes the new space's.
run_dfx AP1.exr --tocolorspace aces2065_1 -o ap1_ap0.exr
[ "$(attr ap1_ap0.exr chromaticities)" = "$(attr AP0.exr chromaticities)" ] && pass \
  || fail "converted file keeps stale chromaticities: $(attr ap1_ap0.exr chromaticities)"

# 2. Integer TIFF and PNG: sRGB-encoded, tagged, read back identically.
oiiotool --pattern constant:color=0.5,0.5,0.5 8x8 3 -d float -o half.exr
for out in u16.tif:uint16 u8.tif:uint8 u16.png:uint16; do
  f=${out%%:*}; t=${out##*:}
  run_dfx half.exr -d "$t" -o "$f"
  expect_rc 0 "write $f"
  # Closed form: the IEC 61966-2-1 code of 0.5 at this depth, and its decode.
  read -r code back <<<"$(srgb_round_trip 0.5 $([ "$t" = uint8 ] && echo 255 || echo 65535))"
  close_to "$f code value (sRGB of 0.5)" "$(avg "$f")" "$code" 1e-6
  [ "$(attr "$f" oiio:ColorSpace)" = '"sRGB"' ] && pass || fail "$f not tagged sRGB"
  run_dfx "$f" --tocolorspace lin_rec709 -o "back_$f.exr"
  close_to "$f read back by dfxtool" "$(avg "back_$f.exr")" "$back" 1e-5
  $OIIO "$f" --tocolorspace lin_rec709 -d float -o "oiio_$f.exr"
  close_to "$f read back by oiiotool" "$(avg "oiio_$f.exr")" "$back" 1e-5
done
run_dfx AP1.exr -o float.tif
expect_out "cannot record the colour space 'acescg'" "float TIFF of ACEScg warns"

# 3. A studio-style config: a space "Linear" with no interop id.
cat > studio.ocio <<'EOF'
ocio_profile_version: 2.1
name: studio-style
search_path: ""
strictparsing: true
luma: [0.2126, 0.7152, 0.0722]
roles:
  default: Linear
  reference: Linear
  scene_linear: Linear
  data: Raw
  color_picking: sRGB
  cie_xyz_d65_interchange: XYZ
file_rules:
  - !<Rule> {name: Default, colorspace: default}
displays:
  sRGB:
    - !<View> {name: Standard, colorspace: sRGB}
active_displays: []
active_views: []
colorspaces:
  - !<ColorSpace> {name: Linear, encoding: scene-linear, isdata: false}
  - !<ColorSpace>
    name: ACEScg
    encoding: scene-linear
    to_scene_reference: !<MatrixTransform> {matrix: [1.70505099, -0.62179212, -0.08325887, 0, -0.13025642, 1.14080474, -0.01054832, 0, -0.02400336, -0.12896898, 1.15297233, 0, 0, 0, 0, 1]}
  - !<ColorSpace>
    name: XYZ
    encoding: scene-linear
    to_scene_reference: !<MatrixTransform> {matrix: [3.2409699, -1.5373832, -0.4986108, 0, -0.9692436, 1.8759675, 0.0415551, 0, 0.0556301, -0.2039770, 1.0569715, 0, 0, 0, 0, 1]}
  - !<ColorSpace>
    name: sRGB
    encoding: sdr-video
    to_scene_reference: !<ExponentWithLinearTransform> {gamma: 2.4, offset: 0.055}
  - !<ColorSpace> {name: Raw, encoding: data, isdata: true}
EOF
run_dfx --colorconfig studio.ocio plain.exr -o studio_lin.exr
expect_rc 0 "studio config"
iinfo -v studio_lin.exr | grep -q colorInteropID && fail "colorInteropID written for 'Linear'" || pass
[ "$(attr studio_lin.exr dfx:ColorSpace)" = '"Linear"' ] && pass || fail "studio dfx:ColorSpace"
[ "$(attr studio_lin.exr chromaticities)" = "0.64, 0.33, 0.3, 0.6, 0.15, 0.06, 0.3127, 0.329" ] && pass \
  || fail "studio Linear chromaticities: $(attr studio_lin.exr chromaticities)"
# The AP1 file (no tag but chromaticities) is the studio config's ACEScg, found by its matrix.
run_dfx --colorconfig studio.ocio AP1.exr -o studio_ap1.exr
[ "$(attr studio_ap1.exr dfx:ColorSpace)" = '"ACEScg"' ] && pass \
  || { fail "AP1 in the studio config"; echo "$OUT"; }
oiiotool plain.exr --attrib colorInteropID lin_ap1_scene -d float -o interop_ap1.exr
run_dfx --colorconfig studio.ocio interop_ap1.exr -o studio_interop.exr
[ "$(attr studio_interop.exr dfx:ColorSpace)" = '"ACEScg"' ] && pass \
  || { fail "colorInteropID lin_ap1_scene in the studio config"; echo "$OUT"; }

# 4. --no-clobber is positional (oiiotool: an -o before it still writes).
oiiotool --pattern constant:color=0.9,0.9,0.9 8x8 3 -d float -o old.exr
cp old.exr before.exr; cp old.exr after.exr
run_dfx half.exr -o before.exr --no-clobber -o after.exr
expect_rc 0 "no-clobber"; expect_out "after.exr already exists, not overwriting." "no-clobber warning"
same "an -o before --no-clobber writes" before.exr half.exr
same "an -o after --no-clobber keeps the file" after.exr old.exr

# 5. Output options as oiiotool's.
run_dfx plain.exr -o:compression=dwaa:100 dwaa.exr
$OIIO plain.exr --compression dwaa:100 -o dwaa_oiio.exr
[ "$(attr dwaa.exr openexr:dwaCompressionLevel)" = 100 ] && pass || fail "dwaa level lost"
[ "$(attr dwaa.exr openexr:dwaCompressionLevel)" = "$(attr dwaa_oiio.exr openexr:dwaCompressionLevel)" ] \
  && pass || fail "dwaa level differs from oiiotool's"
run_dfx plain.exr -d R=half -o dh.exr
oiiotool plain.exr -d R=half -o dh_oiio.exr
[ "$(iinfo dh.exr | sed 's/^[^:]*://')" = "$(iinfo dh_oiio.exr | sed 's/^[^:]*://')" ] && pass \
  || fail "-d R=half: $(iinfo dh.exr) vs $(iinfo dh_oiio.exr)"
for t in uint10 uint12; do
  run_dfx R709.exr --iscolorspace raw -d $t -o d_$t.tif
  oiiotool R709.exr -d $t -o d_${t}_oiio.tif
  [ "$(iinfo d_$t.tif | sed 's/^[^:]*://')" = "$(iinfo d_${t}_oiio.tif | sed 's/^[^:]*://')" ] && pass \
    || fail "-d $t: $(iinfo d_$t.tif) vs $(iinfo d_${t}_oiio.tif)"
  same "-d $t pixels as oiiotool's" d_$t.tif d_${t}_oiio.tif
done
run_dfx plain.exr -d R=nosuch -o bad.exr
expect_rc 1 "-d R=nosuch"; expect_out "unknown data type 'nosuch'" "-d bad type"; expect_no_file bad.exr "-d bad"

# 6. --ch, --colorconvert, --attrib as oiiotool's.
for list in "B,R=G,=0.5,A=1" "2,1,0" "R,G"; do
  run_dfx plain.exr --ch "$list" -o ch.exr
  oiiotool plain.exr --ch "$list" -o ch_oiio.exr
  same "--ch $list" ch.exr ch_oiio.exr
  [ "$(iinfo -v ch.exr | grep 'channel list')" = "$(iinfo -v ch_oiio.exr | grep 'channel list')" ] \
    && pass || fail "--ch $list channel names"
done
run_dfx plain.exr --ch R,Q -o bad.exr
expect_rc 1 "--ch unknown"; expect_out "no channel 'Q'" "--ch unknown"; expect_no_file bad.exr "--ch"
run_dfx plain.exr --colorconvert acescg lin_rec709 -o cc.exr
$OIIO plain.exr --colorconvert acescg lin_rec709 -d float -o cc_oiio.exr
near "--colorconvert acescg lin_rec709" cc.exr cc_oiio.exr 1e-6
[ "$(attr cc.exr dfx:ColorSpace)" = '"lin_rec709"' ] && pass || fail "--colorconvert tag"
run_dfx plain.exr --attrib foo 3 --attrib bar 2.5 --attrib:type=float[2] baz 1,2 --attrib s hello \
  --sattrib n 42 -o at.exr
oiiotool plain.exr --attrib foo 3 --attrib bar 2.5 --attrib:type=float[2] baz 1,2 --attrib s hello \
  --sattrib n 42 -o at_oiio.exr
for a in foo bar baz s n; do
  [ "$(attr at.exr $a)" = "$(attr at_oiio.exr $a)" ] && [ -n "$(attr at.exr $a)" ] && pass \
    || fail "--attrib $a: '$(attr at.exr $a)' vs oiiotool '$(attr at_oiio.exr $a)'"
done
run_dfx plain.exr --attrib:type=float[8] chromaticities "$AP1" -o retag.exr
[ "$(attr retag.exr dfx:ColorSpace)" = '"acescg"' ] && pass || fail "--attrib chromaticities re-tags"

# 7. --info: oiiotool's lines, windows included.
oiiotool plain.exr --origin -4-2 --fullsize 40x20+0+0 -o win.exr
"$DFXTOOL" --info win.exr > info.txt 2>&1; oiiotool --info win.exr > info_oiio.txt 2>&1
[ "$(cat info.txt)" = "$(cat info_oiio.txt)" ] && pass || fail "--info: $(cat info.txt) vs $(cat info_oiio.txt)"
"$DFXTOOL" --info -v win.exr > infov.txt 2>&1; oiiotool --info -v win.exr > infov_oiio.txt 2>&1
for line in "channel list" "pixel data origin" "full/display size" "full/display origin"; do
  [ "$(grep "$line" infov.txt)" = "$(grep "$line" infov_oiio.txt)" ] && pass \
    || fail "--info -v '$line': $(grep "$line" infov.txt) vs $(grep "$line" infov_oiio.txt)"
done

# 8. Multi-part input: a warning naming the file and the count; --subimage selects.
oiiotool --pattern constant:color=0.1,0.1,0.1 8x8 3 --attrib oiio:subimagename beauty \
  --pattern constant:color=0.7,0.7,0.7 8x8 3 --attrib oiio:subimagename spec --siappend -d float -o parts.exr
run_dfx parts.exr -o part0.exr
expect_out "'parts.exr' has 2 subimages" "multi-part warning"
for sel in 1 spec; do
  run_dfx parts.exr --subimage $sel -o part_$sel.exr
  expect_rc 0 "--subimage $sel"
  printf '%s' "$OUT" | grep -q "subimages" && fail "--subimage $sel still warns" || pass
  oiiotool parts.exr --subimage $sel -o part_${sel}_oiio.exr
  same "--subimage $sel as oiiotool" part_$sel.exr part_${sel}_oiio.exr
done
run_dfx parts.exr --subimage 2 -o bad.exr
expect_rc 1 "--subimage 2"; expect_out "no subimage 2" "--subimage 2"; expect_no_file bad.exr "subimage"

# 9. Tiles kept on copy; --scanline and -o:tile= as oiiotool.
oiiotool plain.exr --tile 16 8 -o tiled.exr
run_dfx tiled.exr -o tiled_copy.exr
[ "$(iinfo -v tiled_copy.exr | grep 'tile size')" = "    tile size: 16 x 8" ] && pass || fail "tiles lost on copy"
run_dfx tiled.exr --scanline -o scan.exr
iinfo -v scan.exr | grep -q 'tile size' && fail "--scanline still tiled" || pass
run_dfx plain.exr -o:tile=8x8 t8.exr
[ "$(iinfo -v t8.exr | grep 'tile size')" = "    tile size: 8 x 8" ] && pass || fail "-o:tile=8x8"

# 10. Provenance as oiiotool: Software is this run, the history appended.
run_dfx tiled.exr -o prov.exr
[ "$(attr prov.exr Software)" = "\"DropletFX $("$DFXTOOL" --version | awk '{print $2}') : dfxtool tiled.exr -o prov.exr\"" ] \
  && pass || fail "Software: $(attr prov.exr Software)"
/usr/bin/python3 - tiled.exr prov.exr <<'EOF' && pass || fail "Exif:ImageHistory not appended"
import subprocess, sys
def history(f):
    out = subprocess.run(["iinfo", "-v", f], capture_output=True, text=True).stdout
    return out.split('Exif:ImageHistory: "', 1)[1].split('"', 1)[0]
before, after = history(sys.argv[1]), history(sys.argv[2])
# iinfo prints the line break of the history as the two characters \n.
sys.exit(0 if before and after == before + "\\ndfxtool tiled.exr -o prov.exr" else 1)
EOF
finish
