#!/usr/bin/env bash
# Stack machine, labels, outputs, frames, help and runstats.
# Oracles: oiiotool's conventions; idiff / oiiotool --diff for pixel equality.
source "$(dirname "$0")/lib.bash"

oiiotool --pattern fill:left=0,0,0:right=1,0.5,0.25 40x20 3 -d float -o I.exr
oiiotool --pattern noise:type=uniform:min=0:max=1 40x20 3 -d float -o aug.exr
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=3 40x20 3 -d float -o naug.exr
oiiotool --pattern noise:type=uniform:min=0:max=1:seed=4 40x20 1 -d float -o M.exr

run_dfx --list-ops
expect_rc 0 "--list-ops"; expect_out "DifferentialComposite" "--list-ops"; expect_out "dfx_diffcomp.so" "--list-ops shows the plugin"
run_dfx --help-op DifferentialComposite
expect_rc 0 "--help-op"; expect_out "I_f = M" "--help-op maths"; expect_out "I_naug" "--help-op inputs"
run_dfx --help-op diffcomp
expect_rc 0 "--help-op by verb"
run_dfx --help
expect_rc 0 "--help"; expect_out "--diffcomp" "--help lists operators"; expect_out "--no-clobber" "--help"
run_dfx --version
expect_rc 0 "--version"; expect_out "OpenImageIO" "--version"

# Labels, dup, swap, pop: build the same composite two ways.
run_dfx I.exr aug.exr naug.exr M.exr --diffcomp -o direct.exr
expect_rc 0 "direct"
run_dfx M.exr --label mask naug.exr --label n aug.exr --label a I.exr a n mask --diffcomp -o labelled.exr
expect_rc 0 "labels"
idiff -q -fail 0 direct.exr labelled.exr >/dev/null && pass || fail "labels give the same composite"
run_dfx I.exr naug.exr aug.exr --swap M.exr --dup --pop --diffcomp -o swapped.exr
expect_rc 0 "swap/dup/pop"
idiff -q -fail 0 direct.exr swapped.exr >/dev/null && pass || fail "swap/dup/pop give the same composite"

# -o does not pop: two outputs of the same top, one half, one float.
run_dfx I.exr aug.exr naug.exr M.exr --diffcomp -o:datatype=half h.exr -o f.exr
expect_rc 0 "two outputs"
iinfo h.exr | grep -q half && pass || fail "-o:datatype=half"
iinfo f.exr | grep -q float && pass || fail "default float"
run_dfx -d half I.exr -o dh.exr
iinfo dh.exr | grep -q half && pass || fail "-d half"
run_dfx I.exr --compression piz -o piz.exr
iinfo -v piz.exr | grep -q '"piz"' && pass || fail "--compression piz"
run_dfx I.exr -o:compression=dwaa:45 dwa.exr
expect_rc 0 "compression modifier with a colon value"

# Colour: --tocolorspace, and --iscolorspace tagging (pixels converted on use).
run_dfx I.exr --tocolorspace acescg -o ap1.exr
expect_rc 0 "--tocolorspace"
iinfo -v ap1.exr | grep -q 'lin_ap1_scene' && pass || fail "ACEScg tagged in EXR"
oiiotool --colorconfig "$CFG" I.exr --colorconvert lin_rec709 acescg -d float -o ap1_ref.exr
idiff -q -fail 1e-6 ap1.exr ap1_ref.exr >/dev/null && pass || fail "--tocolorspace agrees with oiiotool"
run_dfx I.exr -o preview.png
expect_rc 0 "png output"
oiiotool --colorconfig "$CFG" I.exr --ociodisplay:from=lin_rec709 sRGB Standard -d uint8 -o preview_ref.png
idiff -q -fail 0 preview.png preview_ref.png >/dev/null && pass || fail "PNG goes through sRGB/Standard"

# Frames: one process runs the range; # and %04d patterns.
for f in 1 2 3; do cp I.exr "in.000$f.exr"; done
run_dfx --frames 1-3 in.#.exr aug.exr naug.exr M.exr --diffcomp -o out.%04d.exr
expect_rc 0 "--frames"
for f in 1 2 3; do [ -f "out.000$f.exr" ] && pass || fail "frame $f written"; done
run_dfx --frames 1-4 in.#.exr -o o.#.exr
expect_rc 1 "missing frame stops the run"; expect_out "in.0004.exr" "missing frame named"

# --runstats: time and peak memory per command.
run_dfx --runstats I.exr aug.exr naug.exr M.exr --diffcomp -o rs.exr
expect_rc 0 "--runstats"; expect_out "dfxtool runtime statistics" "--runstats"
expect_out "Peak memory" "--runstats memory"; expect_out "diffcomp" "--runstats per command"

# No -o: a warning, as oiiotool.
run_dfx I.exr aug.exr naug.exr M.exr --diffcomp
expect_rc 0 "no output"; expect_out "Did you forget -o?" "no output warning"

# Quiet suppresses warnings.
run_dfx -q I.exr aug.exr naug.exr M.exr --diffcomp:bogus=1 -o q.exr
if printf '%s' "$OUT" | grep -q WARNING; then fail "-q still warns"; else pass; fi

# Plugin path: a folder with a broken plugin gives one warning and the host carries on.
mkdir plugins && echo "junk" > plugins/broken.so
OUT="$(DFX_PLUGIN_PATH="$WORK/plugins:$DFX_PLUGIN_PATH" "$DFXTOOL" --list-ops 2>&1)"; RC=$?
expect_rc 0 "broken plugin on the path"; expect_out "broken.so" "broken plugin named"; expect_out "DifferentialComposite" "host carries on"
finish
