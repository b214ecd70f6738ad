#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# CLI: --proxymask and --proxymerge on a small photo made by oiiotool. A sphere
# in front of a plane, merged, covers the frame (oracle: the union of a full
# plane is 1 everywhere, oiiotool --printstats) and names both shapes; a masked
# plane keeps the mask's half (oiiotool's own statistics of the coverage);
# proxies of different cameras and a mask of another size are clear errors
# naming what differs, with no output left behind.
source "$(dirname "$0")/lib.bash"

oiiotool --pattern constant:color=0.2,0.3,0.1 64x48 3 -d float -o photo.exr
oiiotool --pattern constant:color=0 64x48 1 --fill:color=1 32x48+0+0 -d uint8 -o half.png
oiiotool --pattern constant:color=1 32x48 1 -d uint8 -o small.png

run_dfx photo.exr --label photo --proxy:shape=plane:hfov=40:depth=0.6 --label plane \
  photo --proxy:shape=sphere:hfov=40:depth=0.3:radius=10 --label ball \
  plane ball --proxymerge -o merged.exr \
  plane half.png --proxymask -o masked.exr
expect_rc 0 "merge and mask"
stats=$(oiiotool merged.exr --ch A --printstats)
grep -q 'Stats Min: 1.000000' <<<"$stats" && pass || fail "merged coverage not 1 everywhere: $stats"
iinfo -v merged.exr | grep -q 'dfx:proxy: "plane.* + sphere' && pass || fail "dfx:proxy not joined"
avg=$(oiiotool masked.exr --ch A --printstats | sed -n 's/.*Stats Avg: //p' | head -1)
[ "${avg%% *}" = "0.500000" ] && pass || fail "masked coverage mean $avg, wanted 0.5"

run_dfx photo.exr --label photo --proxy:shape=plane:hfov=40 --label a \
  photo --proxy:shape=plane:hfov=50 --label b a b --proxymerge -o bad.exr
expect_rc 1 "different cameras"
expect_out "ERROR: --proxymerge" "different cameras"
expect_out "different cameras (hfov 40 / 50" "different cameras"
expect_no_file bad.exr "different cameras"

run_dfx photo.exr --proxy:shape=plane:hfov=40 small.png --proxymask -o bad2.exr
expect_rc 1 "mask of another size"
expect_out "the mask (second input) is 32x48" "mask of another size"
expect_no_file bad2.exr "mask of another size"
finish
