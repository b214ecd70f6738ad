#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# CLI: --photoenv on a constant photo made by oiiotool. Oracle: the push-pull
# fill of a constant is that constant, so oiiotool's statistics of the
# panorama are the photo's colour everywhere; the size follows width= (2:1)
# and iinfo shows the metadata. A proxy-less stack and an odd width are clear
# errors with no output left behind.
source "$(dirname "$0")/lib.bash"

oiiotool --pattern constant:color=0.25,0.5,0.125 64x48 3 -d float -o photo.exr

run_dfx photo.exr --label photo --proxy:shape=plane:hfov=40:depth=0.6 --label proxy \
  photo proxy --photoenv:width=256 -o env.exr
expect_rc 0 "photoenv"
iinfo env.exr | grep -q '256 x  128' && pass || fail "panorama size: $(iinfo env.exr)"
stats=$(oiiotool env.exr --printstats)
grep -q 'Stats Min: 0.250000 0.500000 0.125000' <<<"$stats" && pass || fail "min: $stats"
grep -q 'Stats Max: 0.250000 0.500000 0.125000' <<<"$stats" && pass || fail "max: $stats"
iinfo -v env.exr | grep -q 'dfx:envsource: "photo"' && pass || fail "dfx:envsource missing"

run_dfx photo.exr --photoenv -o bad.exr
expect_rc 1 "one input"
expect_out "needs 2 inputs (photo, proxy)" "one input"
expect_no_file bad.exr "one input"

run_dfx photo.exr --label photo --proxy:shape=plane:hfov=40 --label proxy \
  photo proxy --photoenv:width=255 -o bad2.exr
expect_rc 1 "odd width"
expect_out "width=255 must be even" "odd width"
expect_no_file bad2.exr "odd width"
finish
