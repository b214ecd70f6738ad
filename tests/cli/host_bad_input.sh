#!/usr/bin/env bash
# Bad input to the host: clear message, non-zero exit, nothing written, no crash.
# Oracle: the behaviour oiiotool documents (error format, no-clobber warning).
source "$(dirname "$0")/lib.bash"

oiiotool --pattern constant:color=0.2,0.4,0.6 32x16 3 -d float -o a.exr
oiiotool --pattern constant:color=0.1,0.1,0.1 32x16 3 -d float -o b.exr
oiiotool --pattern constant:color=0.5 32x16 1 -d float -o m.exr
oiiotool --pattern constant:color=0.1,0.1,0.1 16x16 3 -d float -o small.exr

run_dfx missing.exr a.exr b.exr m.exr --diffcomp -o out.exr
expect_rc 1 "missing file"; expect_out "dfxtool ERROR:" "missing file"; expect_out "missing.exr" "missing file"
expect_out "does not exist" "missing file"; expect_out "Full command line was:" "missing file"
expect_no_file out.exr "missing file"

echo "not an image at all" > garbage.exr
run_dfx garbage.exr -o out.exr
expect_rc 1 "unreadable file"; expect_out "garbage.exr" "unreadable file"; expect_no_file out.exr "unreadable"

head -c 600 a.exr > truncated.exr
run_dfx truncated.exr a.exr b.exr m.exr --diffcomp -o out.exr
expect_rc 1 "truncated EXR"; expect_out "truncated.exr" "truncated EXR"; expect_no_file out.exr "truncated"

# A PNG whose header says width 0.
printf '\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDR\x00\x00\x00\x00\x00\x00\x00\x10\x08\x02\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00\x00IEND\xaeB`\x82' > zero.png
run_dfx zero.png -o out.exr
expect_rc 1 "zero width"; expect_out "zero.png" "zero width"; expect_no_file out.exr "zero width"

run_dfx a.exr small.exr b.exr m.exr --diffcomp -o out.exr
expect_rc 1 "mismatched sizes"; expect_out "32x16" "mismatched sizes"; expect_out "16x16" "mismatched sizes"
expect_no_file out.exr "mismatched sizes"

run_dfx a.exr --iscolorspace NoSuchSpace -o out.exr
expect_rc 1 "unknown colour space"; expect_out "NoSuchSpace" "unknown colour space"; expect_no_file out.exr "unknown cs"
run_dfx -i:colorspace=Bogus a.exr -o out.exr
expect_rc 1 "unknown colour space on -i"; expect_out "Bogus" "unknown colour space on -i"

run_dfx a.exr -o no/such/folder/out.exr
expect_rc 1 "missing output folder"; expect_out "no/such/folder" "missing output folder"

cp a.exr keep.exr; before="$(md5sum keep.exr)"
run_dfx --no-clobber b.exr -o keep.exr
expect_rc 0 "no-clobber"; expect_out "already exists, not overwriting" "no-clobber"
[ "$(md5sum keep.exr)" = "$before" ] && pass || fail "no-clobber overwrote keep.exr"

run_dfx a.exr --diffcop
expect_rc 1 "unknown command"; expect_out "Did you mean --diffcomp?" "unknown command suggests"

run_dfx a.exr b.exr b.exr m.exr --diffcomp:bogus=1 -o out.exr
expect_rc 0 "unknown modifier is a warning"; expect_out "unknown modifier 'bogus'" "unknown modifier named"

run_dfx a.exr --diffcomp
expect_rc 1 "too few inputs"; expect_out "needs 4 inputs" "too few inputs"

run_dfx a.exr -o
expect_rc 1 "-o without a file"

rm -f out.exr
run_dfx --colorconfig /nonexistent/config.ocio a.exr -o out.exr
expect_rc 1 "missing config"; expect_out "/nonexistent/config.ocio" "missing config"; expect_no_file out.exr "missing config"

run_dfx a.exr -o out.obj
expect_rc 1 "image to mesh format"; expect_no_file out.obj "image to obj"

run_dfx --threads abc a.exr -o out.exr
expect_rc 1 "bad thread count"

# Inputs are never overwritten: writing onto the input file replaces it only atomically
# after a successful read; an operator error leaves it untouched.
before="$(md5sum a.exr)"
run_dfx a.exr small.exr b.exr m.exr --diffcomp -o a.exr
[ "$(md5sum a.exr)" = "$before" ] && pass || fail "failed command changed its input"
finish
