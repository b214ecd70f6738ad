#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# CLI: the sample photo with its committed proxy parameters gives a PROXY image
# (oracle: iinfo/oiiotool read back the channels, metadata and coverage), and a
# proxy without its radius is a clear error with no output file.
set -eu
DFX="$1"
SRC="${DFX_SOURCE_DIR:?}"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

"$DFX" "$SRC/samples/photo/leaf.jpg" $(cat "$SRC/samples/photo/leaf_proxy.txt") \
    -d half -o "$T/proxy.exr"
info=$(iinfo -v "$T/proxy.exr")
for ch in N.X N.Y N.Z P.X P.Y P.Z A; do
    grep -q "$ch" <<<"$info" || { echo "missing channel $ch"; exit 1; }
done
grep -q 'dfx:hfov: 11.85' <<<"$info" || { echo "dfx:hfov missing"; exit 1; }
grep -q 'dfx:proxy: "cylinder' <<<"$info" || { echo "dfx:proxy missing"; exit 1; }
# The cylinder covers the whole photo (the parameters were chosen so).
stats=$(oiiotool "$T/proxy.exr" --ch A --printstats)
grep -q 'Stats Min: 1.000000' <<<"$stats" || { echo "coverage not 1 everywhere: $stats"; exit 1; }

if "$DFX" "$SRC/samples/photo/leaf.jpg" --proxy:shape=sphere -o "$T/bad.exr" 2>"$T/err"; then
    echo "a sphere without radius was accepted"; exit 1
fi
grep -q 'ERROR: --proxy' "$T/err" && grep -q 'radius' "$T/err" || { cat "$T/err"; exit 1; }
[ ! -e "$T/bad.exr" ] || { echo "partial output left behind"; exit 1; }
echo "proxy_leaf: ok"
