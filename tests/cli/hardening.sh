#!/usr/bin/env bash
# Issue 17, hostile and careless input: every case gives a clear error (exit 1,
# a message naming the input and what is wrong) or a documented warning, never
# a crash, a hang or a NaN; no output file is left or replaced.
source "$(dirname "$0")/lib.bash"

oiiotool --pattern constant:color=0.2,0.4,0.6 32x16 3 -d float -o a.exr
oiiotool --pattern constant:color=0.1,0.1,0.1 32x16 3 -d float -o b.exr
oiiotool --pattern constant:color=0.5 32x16 1 -d float -o m.exr
oiiotool --pattern constant:color=0.5 200x150 3 --attrib oiio:ColorSpace sRGB -d uint8 -o photo.png

# expect_crash_free: not killed by a signal (exit 128+N) or an abort.
expect_no_signal() { if [ "$RC" -ge 128 ]; then fail "$1: killed by signal $((RC - 128))"; echo "$OUT"; else pass; fi; }

# --- Image headers declaring huge sizes: refused from the header, before any read.
python3 - <<'EOF'
import struct, zlib
# A 150-byte TIFF declaring 1000000 x 1000000, 8-bit grey, one strip of 16 bytes.
entries = [(256, 4, 1, 1000000), (257, 4, 1, 1000000), (258, 3, 1, 8), (259, 3, 1, 1),
           (262, 3, 1, 1), (273, 4, 1, 8 + 2 + 12 * 9 + 4), (277, 3, 1, 1),
           (278, 4, 1, 1000000), (279, 4, 1, 16)]
ifd = struct.pack('<H', len(entries))
for tag, typ, count, value in entries:
    ifd += struct.pack('<HHII', tag, typ, count, value) if typ == 4 else struct.pack('<HHIHH', tag, typ, count, value, 0)
ifd += struct.pack('<I', 0)
open('huge.tif', 'wb').write(b'II*\x00' + struct.pack('<I', 8) + ifd + b'\x00' * 16)
# A PNG declaring 100000 x 100000 RGB with a few compressed rows (a "bomb").
def chunk(kind, data):
    return struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff)
ihdr = struct.pack('>IIBBBBB', 100000, 100000, 8, 2, 0, 0, 0)
idat = zlib.compress(b'\x00' * (1 + 3 * 100000) * 4)
open('bomb.png', 'wb').write(b'\x89PNG\r\n\x1a\n' + chunk(b'IHDR', ihdr) + chunk(b'IDAT', idat) + chunk(b'IEND', b''))
EOF
run_dfx huge.tif -o out.exr
expect_rc 1 "huge TIFF header"; expect_no_signal "huge TIFF header"
expect_out "dfxtool ERROR: read huge.tif : reading 'huge.tif' (1000000x1000000, 1 channel, as float) would need" "huge TIFF message"
expect_out "more than the memory budget of" "huge TIFF budget"; expect_no_file out.exr "huge TIFF"

run_dfx bomb.png -o out.exr
expect_rc 1 "PNG bomb"; expect_no_signal "PNG bomb"; expect_out "'bomb.png' (100000x100000, 3 channels, as float)" "PNG bomb message"
expect_no_file out.exr "PNG bomb"

# A JPEG whose SOF header is patched to 65000 x 65000.
oiiotool --pattern constant:color=0.3,0.5,0.7 16x16 3 -d uint8 -o small.jpg
python3 - <<'EOF'
data = bytearray(open('small.jpg', 'rb').read())
for k in range(len(data) - 9):
    if data[k] == 0xFF and data[k + 1] in (0xC0, 0xC1, 0xC2):
        data[k + 5:k + 9] = (65000).to_bytes(2, 'big') * 2
        break
open('patched.jpg', 'wb').write(bytes(data))
EOF
run_dfx patched.jpg -o out.exr
expect_rc 1 "patched JPEG"; expect_no_signal "patched JPEG"; expect_out "'patched.jpg' (65000x65000, 3 channels, as float) would need" "patched JPEG message"
expect_no_file out.exr "patched JPEG"

# --maxmem: the budget the same check uses; a bad size is an error.
run_dfx --maxmem 4K a.exr -o out.exr
expect_rc 1 "--maxmem 4K"; expect_out "reading 'a.exr' (32x16, 3 channels, as float) would need 12.0 KiB, more than the memory budget of 4.00 KiB (--maxmem 4K)" "--maxmem message"
expect_no_file out.exr "--maxmem"
run_dfx --maxmem 1G a.exr -o out.exr
expect_rc 0 "--maxmem 1G"; [ -f out.exr ] && pass || fail "--maxmem 1G wrote nothing"; rm -f out.exr
for bad in abc -1G 1e400 0 1X; do
  run_dfx --maxmem "$bad" a.exr -o out.exr
  expect_rc 1 "--maxmem $bad"; expect_out "dfxtool ERROR: --maxmem : '$bad' is not a memory size" "--maxmem $bad message"
  expect_no_file out.exr "--maxmem $bad"
done

# --- Mesh files whose PLY header declares more than the file holds: refused from
# the header, before the importer allocates for a billion vertices.
for kind in binary_little_endian ascii; do
  printf 'ply\nformat %s 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n' "$kind" > huge.ply
  head -c 64 /dev/zero >> huge.ply
  run_dfx huge.ply -o out.obj
  expect_rc 1 "PLY declaring 1e9 vertices ($kind)"
  # binary: 1e9 × 12 bytes = 11.2 GiB; ASCII: at least "0 " per property, 5.59 GiB
  expect_out "cannot read 'huge.ply': the PLY header declares" "huge PLY message ($kind)"
  expect_out "of elements but the file has 64 bytes after it (truncated or corrupt)" "huge PLY body ($kind)"
  expect_no_file out.obj "huge PLY ($kind)"
done
# A PLY header without end_header (the mesh fuzzer's find: the importer read it for ever).
printf 'ply\nformat ascii 1.0\x01ply\nforma\nelement vertex 4\npropertt ay' > noend.ply
OUT="$(timeout 60 "$DFXTOOL" noend.ply -o out.obj 2>&1)"; RC=$?
expect_rc 1 "PLY without end_header"
expect_out "cannot read 'noend.ply': the PLY header has no end_header line" "PLY without end_header message"
expect_no_file out.obj "PLY without end_header"
# A first line that only starts with "ply" (the mesh fuzzer's second find: the same hang).
printf 'ply\xcc\nformat ascii 1.0\nelement vertex 4\nproperty float x\n' > badmagic.ply
OUT="$(timeout 60 "$DFXTOOL" badmagic.ply -o out.obj 2>&1)"; RC=$?
expect_rc 1 "PLY whose first line is not 'ply'"
expect_out "cannot read 'badmagic.ply': the first line of a PLY file must be 'ply'" "PLY first line message"
expect_no_file out.obj "PLY whose first line is not 'ply'"
# Contents that are not what the extension says (the mesh fuzzer's fourth find: the
# PLY header above named .gltf, which Open Asset Import handed to its PLY importer
# once the glTF one declined it, and the same endless read).
cp noend.ply noend.gltf; cp noend.ply noend.obj
printf 'glTF\x02\x00\x00\x00' > magic.gltf; printf '{"asset":{"version":"2.0"}}' > json.glb
for f in noend.gltf noend.obj magic.gltf json.glb; do
  case "$f" in
    noend.*) want="its contents are a PLY file, not .${f##*.} data" ;;
    magic.gltf) want="its contents are a binary glTF (.glb) file, not .gltf data" ;;
    json.glb) want="a .glb file must start with 'glTF'" ;;
  esac
  OUT="$(timeout 60 "$DFXTOOL" "$f" -o out.obj 2>&1)"; RC=$?
  expect_rc 1 "mesh contents against extension ($f)"; expect_no_signal "mesh contents ($f)"
  expect_out "cannot read '$f': $want" "mesh contents message ($f)"
  expect_no_file out.obj "mesh contents ($f)"
done
rm -f noend.gltf noend.obj magic.gltf json.glb
rm -f badmagic.ply noend.ply
# Faces whose corners are garbage (the mesh fuzzer's third find): Debian's Open Asset
# Import aborted the process on an assertion in its triangulation.
echo 'cGx5CmZvcm1hdCBhc2NpaSAxLjAKZWxlbWVudHkKZm9ybWF0IGFzY2lpIDEuMAplbGVtZW50IHZlcnRleCA0CnByb3BlcnR5IGZsb2F0IHgKcHJvcC5ydHkgZmxvYXQgeQpwcm9wZXJ0eSBmbG9hdCB6CmVsZW1lbnQgZmFjZSA0CnByb3BlcnR5IGxpc3QgdWNoYXIgaW50IHZlcnRleF9pbmRpY2VzCmVuZF9oZWFkZXIKMCAwIDAKMSAwIDAKMCAxIDAKMAAAf//8xlLpIDMK' | base64 -d > badface.ply
OUT="$(timeout 60 "$DFXTOOL" badface.ply -o out.obj 2>&1)"; RC=$?
expect_rc 1 "PLY with garbage faces"; expect_no_signal "PLY with garbage faces"
expect_out "cannot read 'badface.ply': face 0 of mesh 0 has no corners or a corner beyond its 4 vertices" "PLY garbage faces message"
expect_no_file out.obj "PLY with garbage faces"
rm -f badface.ply

# A glTF whose accessors declare 10^9 vertices (2·10^9 indices) in a 42-byte buffer:
# Open Asset Import's glTF 2 reader checks each accessor against its buffer view
# before it allocates (so DropletFX adds no check of its own; docs/design.md §14).
python3 - <<'EOF'
import base64, json, struct
buf = struct.pack('<9f', 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack('<3H', 0, 1, 2) + b'\0\0'
for name, counts in (('huge_vertices.gltf', (10**9, 3)), ('huge_indices.gltf', (3, 2 * 10**9))):
    json.dump({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
               "nodes": [{"mesh": 0}],
               "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
               "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64,"
                            + base64.b64encode(buf).decode()}],
               "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36},
                               {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
               "accessors": [{"bufferView": 0, "componentType": 5126, "count": counts[0],
                              "type": "VEC3", "max": [1, 1, 0], "min": [0, 0, 0]},
                             {"bufferView": 1, "componentType": 5123, "count": counts[1],
                              "type": "SCALAR"}]}, open(name, 'w'))
EOF
for g in huge_vertices huge_indices; do
  run_dfx "$g.gltf" -o out.obj
  expect_rc 1 "glTF $g"; expect_no_signal "glTF $g"
  expect_out "cannot read '$g.gltf': GLTF: Accessor with offset/length (0/4000000000) is out of range" "glTF $g message"
  expect_no_file out.obj "glTF $g"
done
rm -f huge_vertices.gltf huge_indices.gltf

# --- Only regular files are read: a FIFO would block for ever.
mkfifo pipe.exr
OUT="$(timeout 20 "$DFXTOOL" pipe.exr -o out.exr 2>&1)"; RC=$?
expect_rc 1 "FIFO input"; expect_out "cannot read 'pipe.exr': not a regular file (a FIFO)" "FIFO message"
expect_no_file out.exr "FIFO"
rm -f pipe.exr

# --- Truncated data: a JPEG cut in half is an error, not half an image.
oiiotool --pattern fill:top=0,0,0:bottom=1,1,1 256x256 3 -d uint8 -o full.jpg
head -c "$(($(stat -c %s full.jpg) / 2))" full.jpg > half.jpg
run_dfx half.jpg -o out.exr
expect_rc 1 "truncated JPEG"; expect_out "dfxtool ERROR: read half.jpg : cannot read 'half.jpg'" "truncated JPEG message"
expect_no_file out.exr "truncated JPEG"; rm -f out.exr
# A PNG cut in half is refused by the chunk walk; one whose chunks are whole but
# whose compressed rows stop half-way reaches libpng's error path (under the
# sanitizer build LeakSanitizer checks that it frees what it allocated).
oiiotool --pattern fill:top=0,0,0:bottom=1,1,1 256x256 3 -d uint8 -o full.png
head -c "$(($(stat -c %s full.png) / 2))" full.png > half.png
run_dfx half.png -o out.exr
expect_rc 1 "truncated PNG"; expect_out "cannot read 'half.png': the PNG chunk 'IDAT'" "truncated PNG message"
expect_no_file out.exr "truncated PNG"
python3 - <<'EOF'
import struct, zlib
d = open('full.png', 'rb').read()
out, i = d[:8], 8
while i < len(d):
    n = struct.unpack('>I', d[i:i + 4])[0]
    kind, data = d[i + 4:i + 8], d[i + 8:i + 8 + n]
    if kind == b'IDAT':
        data = data[:len(data) // 2]
    out += struct.pack('>I', len(data)) + kind + data + struct.pack('>I', zlib.crc32(kind + data) & 0xffffffff)
    i += 12 + n
open('short_rows.png', 'wb').write(out)
EOF
run_dfx short_rows.png -o out.exr
expect_rc 1 "PNG with short rows"; expect_out "cannot read 'short_rows.png': PNG read error: Not enough image data" "short rows message"
expect_no_file out.exr "PNG with short rows"; rm -f out.exr

# --- Which reader: the extension's, else the one the first bytes name; bytes of
# no image format are refused before any reader (camera raw, JPEG 2000, ...) opens them.
head -c 300 /dev/urandom > noise.png; printf 'not an image' > noext
run_dfx noise.png -o out.exr
expect_rc 1 "random bytes as .png"; expect_no_signal "random bytes as .png"
expect_out "cannot read 'noise.png': its contents are not .png data, and its first bytes match no image format DropletFX reads" "random bytes message"
expect_no_file out.exr "random bytes as .png"
run_dfx noext -o out.exr
expect_rc 1 "no extension"; expect_out "cannot read 'noext': it has no extension, and its first bytes match no image format" "no extension message"
expect_no_file out.exr "no extension"
cp full.png mislabelled.jpg
run_dfx mislabelled.jpg -o out.exr
expect_rc 0 "a PNG named .jpg reads (by its first bytes)"
run_dfx full.png -o ref.exr
idiff -q -fail 0 out.exr ref.exr > /dev/null 2>&1 && pass || fail "the mislabelled PNG's pixels differ from the PNG's"
rm -f out.exr ref.exr noise.png noext mislabelled.jpg

# A GIF whose screen is 44860x42985 (the image fuzzer's find: OpenImageIO 2.4's GIF
# reader threw std::length_error out of its open and dfxtool aborted), as .gif and,
# found by its first bytes, as .png.
echo 'AUdJRjg3YTyv6acAAAABAGAwACGksAlvRkZzAAAAaT0wLDAsUE5HDQoaCgAAAA1JSERSAAAACAAAAAQIAgAAADyv6acAAAABAGAwACGksAlvRkZzAAAAaT0wLDAsMHRvbQ==' \
  | base64 -d | tail -c +2 > hostile.gif
cp hostile.gif hostile_gif.png
for f in hostile.gif hostile_gif.png; do
  run_dfx "$f" -o out.exr
  expect_rc 1 "hostile GIF screen ($f)"; expect_no_signal "hostile GIF screen ($f)"
  expect_out "cannot read '$f': its GIF screen of 44860x42985 pixels is more than OpenImageIO's GIF reader can hold" "hostile GIF message ($f)"
  expect_no_file out.exr "hostile GIF ($f)"
done
rm -f hostile.gif hostile_gif.png

# A JPEG whose APP13 (Photoshop IPTC) segment declares more IPTC bytes than it holds
# (the image fuzzer's find: OpenImageIO 2.4 reads past its copy of the segment,
# a heap overflow under AddressSanitizer), right after the start of image and after
# bytes libjpeg skips to find it.
oiiotool --pattern constant:color=0.2,0.4,0.6 16x16 3 -d uint8 -o small.jpg
app13='\xff\xed\x00\x29Photoshop 3.0\x008BIM\x04\x04\x00\x00\x00\x00\x00\x78\x1c\x02\x78\x00\x73abcdefgh'
{ head -c 2 small.jpg; printf "$app13"; tail -c +3 small.jpg; } > iptc_long.jpg
{ head -c 2 small.jpg; printf 'skipped!'; printf "$app13"; tail -c +3 small.jpg; } > iptc_long_after_junk.jpg
for f in iptc_long.jpg iptc_long_after_junk.jpg; do
  run_dfx "$f" -o out.exr
  expect_rc 1 "APP13 IPTC past its segment ($f)"; expect_no_signal "APP13 IPTC ($f)"
  expect_out "cannot read '$f': the JPEG's APP13 segment at byte" "APP13 IPTC message ($f)"
  expect_out "declares 120 bytes of IPTC metadata but holds 13 (corrupt)" "APP13 IPTC sizes ($f)"
  expect_no_file out.exr "APP13 IPTC ($f)"
done
# The same segment with its true IPTC size reads, and its caption is kept.
{ head -c 2 small.jpg; printf '\xff\xed\x00\x29Photoshop 3.0\x008BIM\x04\x04\x00\x00\x00\x00\x00\x0d\x1c\x02\x78\x00\x08abcdefgh'; tail -c +3 small.jpg; } > iptc_ok.jpg
run_dfx iptc_ok.jpg -o out.exr
expect_rc 0 "a sound APP13 IPTC segment reads"
iinfo -v out.exr | grep -q 'IPTC:Caption: "abcdefgh"' && pass || fail "the sound IPTC caption was not kept"
rm -f small.jpg iptc_long.jpg iptc_long_after_junk.jpg iptc_ok.jpg out.exr

# --- Frames: checked integers, no overflow, no huge lists.
run_dfx --frames 2147483647 a.exr -o "f_#.exr"
expect_rc 0 "--frames INT_MAX"; [ -f f_2147483647.exr ] && pass || fail "--frames 2147483647 did not write frame 2147483647"
rm -f f_*.exr
run_dfx --frames 1-3x2147483647 a.exr -o "f_#.exr"
expect_rc 0 "--frames step INT_MAX"
[ "$(ls f_*.exr | tr '\n' ' ')" = "f_0001.exr " ] && pass || fail "--frames 1-3x2147483647 wrote $(ls f_*.exr)"
rm -f f_*.exr
run_dfx --frames 1-1000000000 a.exr -o "f_#.exr"
expect_rc 1 "--frames 1e9"; expect_no_signal "--frames 1e9"
expect_out "frame range '1-1000000000' has 1000000000 frames, more than the 1000000 dfxtool runs in one command" "--frames 1e9 message"
expect_no_file f_0001.exr "--frames 1e9"
run_dfx --frames 99999999999 a.exr -o "f_#.exr"
expect_rc 1 "--frames 99999999999"; expect_out "'99999999999' is not a frame number within [-2147483648, 2147483647]" "--frames wrap message"
expect_no_file f_1215752191.exr "--frames wrap"
for bad in 1.5 1-3x0 1-3x1.5 1-abc 1e3 ""; do
  run_dfx --frames "$bad" a.exr -o "f_#.exr"
  expect_rc 1 "--frames '$bad'"; expect_out "dfxtool ERROR: --frames :" "--frames '$bad' message"
done
[ -z "$(ls f_* 2>/dev/null)" ] && pass || fail "a bad --frames wrote $(ls f_*)"
run_dfx --threads 99999999999 a.exr -o out.exr
expect_rc 1 "--threads overflow"; expect_out "'99999999999' is not a thread count" "--threads overflow message"

# --- Integer parameters: a non-integer is an error, not truncated.
run_dfx photo.png --proxy --hanging:m=2.5 "50,50,10" -o h.obj
expect_rc 1 "m=2.5"; expect_out "'m' must be an integer, got '2.5'" "m=2.5 message"; expect_no_file h.obj "m=2.5"
run_dfx photo.png --proxy --hanging:m=5000000000 "50,50,10" -o h.obj
expect_rc 1 "m=5e9"; expect_out "'m' = 5000000000 is outside" "m=5e9 message"; expect_no_file h.obj "m=5e9"

# --- Unterminated quote and unknown compression / extension.
run_dfx a.exr b.exr b.exr m.exr "--diffcomp:x='abc" -o out.exr
expect_rc 1 "unterminated quote"; expect_out "unterminated ' quote in '--diffcomp:x='abc'" "unterminated quote message"
expect_no_file out.exr "unterminated quote"
run_dfx a.exr --compression foo -o out.exr
expect_rc 1 "--compression foo"; expect_out "unknown EXR compression 'foo'" "--compression foo message"
expect_no_file out.exr "--compression foo"
run_dfx a.exr -o o.xyz
expect_rc 1 "unknown extension"; expect_out "cannot write 'o.xyz': OpenImageIO could not find a format writer for" "unknown extension message"
expect_no_file o.xyz "unknown extension"

# --- No silent NaN: non-finite or out-of-range coverage M in --diffcomp.
oiiotool --pattern constant:color=0 32x16 1 -d float --powc -1 -o m_inf.exr
oiiotool m_inf.exr --mulc 0 -o m_nan.exr
oiiotool --pattern constant:color=-0.5 32x16 1 -d float -o m_neg.exr
run_dfx a.exr b.exr b.exr m_nan.exr --diffcomp -o out.exr
expect_rc 1 "NaN M"; expect_out "input 'M' ('m_nan.exr') has 512 NaN values (first at pixel (0, 0), channel 'Y')" "NaN M message"
expect_no_file out.exr "NaN M"
run_dfx a.exr b.exr b.exr m_inf.exr --diffcomp -o out.exr
expect_rc 1 "Inf M"; expect_out "has 512 infinite values" "Inf M message"; expect_no_file out.exr "Inf M"
run_dfx a.exr b.exr b.exr m_neg.exr --diffcomp -o out.exr
expect_rc 1 "negative M"; expect_out "input 'M' (coverage, first channel) ranges over [-0.5, -0.5], outside [0, 1]" "negative M message"
expect_no_file out.exr "negative M"

# --- Hanging droplets: huge radius, huge counts, garbage placement files.
run_dfx photo.png --proxy --hanging "50,50,1e308" -o h.obj
expect_rc 1 "radius 1e308"; expect_out "radius = 1e+308 pixels is larger than the 100000 pixels allowed" "radius 1e308 message"
expect_no_file h.obj "radius 1e308"
python3 -c "
import sys
with open('million.csv', 'w') as f:
    f.write('x,y,radius\n')
    for k in range(1000000): f.write('100,75,5\n')"
start=$(date +%s)
run_dfx photo.png --proxy --hanging million.csv -o h.obj
expect_rc 1 "10^6 droplets"; expect_out "1000000 hanging droplets would need" "10^6 droplets message"
[ $(( $(date +%s) - start )) -lt 60 ] && pass || fail "10^6 droplets took over 60 s"
expect_no_file h.obj "10^6 droplets"
printf 'a,b,c\n1,2,3\n' > abc.csv
run_dfx photo.png --proxy --hanging abc.csv -o h.obj
expect_rc 1 "a,b,c CSV"; expect_out "'abc.csv' line 1: 'a,b,c' is not a list of numbers" "a,b,c message"; expect_no_file h.obj "a,b,c"
printf ';\n' > semi.csv
run_dfx photo.png --proxy --hanging semi.csv -o h.obj
expect_rc 1 "; CSV"; expect_out "'semi.csv' holds no placements" "; CSV message"; expect_no_file h.obj "; CSV"
: > empty.csv
run_dfx photo.png --proxy --hanging empty.csv -o h.obj
expect_rc 1 "empty CSV"; expect_out "'empty.csv' holds no placements" "empty CSV message"; expect_no_file h.obj "empty CSV"
printf '50,50,10\n' | iconv -f UTF-8 -t UTF-16 > utf16.csv
run_dfx photo.png --proxy --hanging utf16.csv -o h.obj
expect_rc 1 "UTF-16 CSV"; expect_out "'utf16.csv' is not text: byte 0x" "UTF-16 message"; expect_no_file h.obj "UTF-16 CSV"
printf '50,50,10,1.5,2.5,4\n' > frac.csv
run_dfx photo.png --proxy --hanging frac.csv -o h.obj
expect_rc 1 "m 2.5 in CSV"; expect_out "m = 2.5 and n = 4 must be whole numbers" "m 2.5 CSV message"; expect_no_file h.obj "m 2.5 CSV"
printf '[{"x": 50, "y": 50, "radius": 10, "m": 2.5}]' > frac.json
run_dfx photo.png --proxy --hanging frac.json -o h.obj
expect_rc 1 "m 2.5 in JSON"; expect_out "\"m\" must be a whole number in [0, 1024], got 2.5" "m 2.5 JSON message"; expect_no_file h.obj "m 2.5 JSON"
mkfifo p.csv
OUT="$(timeout 20 "$DFXTOOL" photo.png --proxy --hanging p.csv -o h.obj 2>&1)"; RC=$?
expect_rc 1 "FIFO placements"; expect_out "cannot read 'p.csv': not a regular file (a FIFO)" "FIFO placements message"
rm -f p.csv

# --- A proxy whose P is zeroed: the cause, not "coverage 1.00 < 0.5".
"$DFXTOOL" photo.png --proxy -o proxy.exr >/dev/null 2>&1
oiiotool proxy.exr -ch "N.X,N.Y,N.Z,P.X=0.0,P.Y=0.0,P.Z=0.0,A" -o zeroP.exr
run_dfx zeroP.exr --hanging "100,75,5" -o h.obj
expect_out "has no usable surface (P or N is zero" "zeroed P message"

finish
