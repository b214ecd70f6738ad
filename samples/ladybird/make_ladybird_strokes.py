#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Draw the stroke images of ladybird.jpg: ladybird_materials.png and ladybird_droplets.png.

Run from anywhere with Debian's python (numpy) and oiiotool on PATH:
    /usr/bin/python3 samples/ladybird/make_ladybird_strokes.py

Both follow the stem, the cylinder of ladybird_proxy.txt (read here): its axis runs from
p0 to p1 in pixels; its apparent half-width is `radius` at p0 (pixels at p0's depth) and
radius·depth/depth1 at p1, since a point of the axis at fraction u from p0 has the camera
depth (1 − u)·depth + u·depth1 (u taken along the image axis: a first-order approximation).

ladybird_materials.png (plugins/strokesolve/README.md encoding, one channel,
label = round(value·255)): label 1 = material 1 (the green stem) lit by the sun.
Strokes are 5 px wide bars across the axis, every 20 px along it, each from −0.9 to +0.15
of the local half-width above the axis: they cross the normals, so the albedo smoothness
ties pixels of different shading together (lines along the axis each see one normal, and
a per-line albedo absorbs any sun/sky split). They leave out the stem's specular line at
≈ +0.2…+0.55 half-widths (near white, e.g. (220, 243, 187) against the diffuse
(160, 200, 100) at x = 1600: strokes there drove the sky to zero and bound the
colour-order constraints), and reach down to the underside, lit by ambient light alone,
which measures the sky: the former bars from −0.3 left it out and, at their optimum,
wanted a negative red sky (a colour-order warning); these converge to lights inside the
order (samples/ladybird/README.md, "The solve"). Pieces along the stem leave out the pale node at x 1060–1130, the
ladybird and its shadow at x 1660–1930, and the ends (x < 1020; x > 1940, where the
cylinder's flat end cuts the top of the bars).

ladybird_droplets.png (white strokes for --heightfield): 6 beads along the stem, ellipses
elongated along the axis (semi-axes a along, b across), centred a little above the axis
(offset −0.15 half-widths, towards the lit top); b stays ≤ 0.62 of the half-width so the
whole droplet lies on the proxy.
"""
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import ellipse, pixel_centres, read_ppm, write_label_png  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
photo = os.path.join(here, "ladybird.jpg")
W, H = 2560, 1600


def proxy_params():
    text = open(os.path.join(here, "ladybird_proxy.txt")).read().strip()
    fields = dict(kv.split("=", 1) for kv in text.split(":")[1:])
    p0 = np.array([float(v) for v in fields["p0"].split(",")])
    p1 = np.array([float(v) for v in fields["p1"].split(",")])
    d0 = float(fields["depth"])
    d1 = float(fields.get("depth1", d0))
    return p0, p1, float(fields["radius"]), d0, d1


p0, p1, radius, d0, d1 = proxy_params()
axis = p1 - p0
length = float(np.hypot(*axis))
u_dir = axis / length
n_dir = np.array([u_dir[1], -u_dir[0]])  # across the axis, pointing up in the image

yy, xx = pixel_centres(W, H)
rel_x, rel_y = xx - p0[0], yy - p0[1]
along = rel_x * u_dir[0] + rel_y * u_dir[1]  # pixels from p0 along the axis
across = rel_x * n_dir[0] + rel_y * n_dir[1]  # pixels above the axis
u = np.clip(along / length, 0.0, 1.0)
half_width = radius * d0 / ((1.0 - u) * d0 + u * d1)  # apparent radius, pixels


def excluded(x):
    return (x < 1020) | ((x > 1060) & (x < 1130)) | ((x > 1660) & (x < 1930)) | (x > 1940)


# Material strokes: 5 px wide bars across the stem, every SPACING px along the kept stem,
# each from LOW to HIGH half-widths above the axis.
SPACING, LOW, HIGH = 20.0, -0.9, 0.15
materials = np.zeros((H, W), np.uint8)
for s0 in np.arange(SPACING / 2, length, SPACING):
    bar = (np.abs(along - s0) <= 2.5) & (across >= LOW * half_width)
    bar &= across <= HIGH * half_width
    bar &= ~excluded(xx)
    materials[bar] = 1

# Droplet strokes: (x of the centre on the axis, a, b) in pixels.
beads = [(1170, 18, 11), (1260, 26, 12), (1365, 15, 10), (1460, 24, 13), (1552, 14, 10),
         (1625, 11, 8)]
droplets = np.zeros((H, W), np.uint8)
for bx, a, b in beads:
    s = (bx - p0[0]) / u_dir[0]  # along-axis position of the bead whose axis point has x = bx
    centre_across = -0.15 * radius * d0 / ((1 - s / length) * d0 + s / length * d1)
    hw = radius * d0 / ((1 - s / length) * d0 + s / length * d1)
    if b > 0.62 * hw:
        sys.exit("bead at x=%d: b=%d is more than 0.62 of the half-width %.1f" % (bx, b, hw))
    inside = ellipse(along, across, s, centre_across, a, b)
    droplets[inside] = 255

# Droplet strokes on the blade (ladybird_blade_mask.png, fit_ladybird_blade.py): (y of the
# centre on the blade's centre line x = 839.1 - 0.6895 (y - 1400), offset across it in px,
# a along the blade, b across it), all inside the mask.
BLADE_DIR = np.array([-0.6895, 1.0]) / np.hypot(0.6895, 1.0)  # down the blade
BLADE_ACROSS = np.array([BLADE_DIR[1], -BLADE_DIR[0]])
blade_beads = [(1255, 25, 34, 28), (1335, -30, 52, 44), (1420, 60, 24, 21), (1470, -20, 36, 31),
               (1545, 40, 20, 18)]
with tempfile.TemporaryDirectory() as tmp:
    ppm = os.path.join(tmp, "mask.ppm")
    subprocess.run(["oiiotool", os.path.join(here, "ladybird_blade_mask.png"), "--ch", "0,0,0",
                    "-d", "uint8", "-o", ppm], check=True, capture_output=True)
    mask = read_ppm(ppm)[..., 0] > 127
for by, off, a, b in blade_beads:
    centre = np.array([839.1 - 0.6895 * (by - 1400), by]) + off * BLADE_ACROSS
    u = (xx - centre[0]) * BLADE_DIR[0] + (yy - centre[1]) * BLADE_DIR[1]
    v = (xx - centre[0]) * BLADE_ACROSS[0] + (yy - centre[1]) * BLADE_ACROSS[1]
    inside = ellipse(u, v, 0.0, 0.0, a, b)
    if not mask[inside].all():
        sys.exit("blade bead at y=%d leaves the blade mask" % by)
    droplets[inside] = 255


with tempfile.TemporaryDirectory() as tmp:
    write_label_png(materials, os.path.join(here, "ladybird_materials.png"), tmp)
    write_label_png(droplets, os.path.join(here, "ladybird_droplets.png"), tmp)
print("wrote ladybird_materials.png (%d stroke pixels) and ladybird_droplets.png (%d beads on "
      "the stem, %d on the blade, %d pixels)" % (int((materials > 0).sum()), len(beads),
                                               len(blade_beads), int((droplets > 0).sum())),
      file=sys.stderr)
