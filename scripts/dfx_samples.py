# SPDX-License-Identifier: Apache-2.0
"""Small helpers shared by the sample scripts (numpy + oiiotool on PATH).

Imported by samples/ladybird/make_ladybird_strokes.py, samples/raindrops/make_raindrops_strokes.py,
samples/photo/make_leaf_materials.py and scripts/realism_stats.py (each puts scripts/ on
sys.path):

- pixel_centres(W, H): the (yy, xx) grids of pixel centres (+0.5);
- ellipse(u, v, cu, cv, a, b): the filled ellipse ((u−cu)/a)² + ((v−cv)/b)² ≤ 1 on any
  coordinate grids u, v (image x/y, or along/across an axis);
- read_ppm(path): a binary P6 file as an (h, w, 3) uint8 array;
- read_rgb8(path, tmp): any image oiiotool reads, as 8-bit R, G, B (via a PPM in tmp);
- write_label_png(labels, out_png, tmp): a one-channel uint8 array as a PNG tagged sRGB
  (the readers resolve its colour space; a data input is never converted), without the
  command line (and so the temporary path) in its metadata: the same array gives the same
  bytes.
"""
import os
import subprocess

import numpy as np


def pixel_centres(W, H):
    return np.mgrid[0:H, 0:W] + 0.5


def ellipse(u, v, cu, cv, a, b):
    return ((u - cu) / a) ** 2 + ((v - cv) / b) ** 2 <= 1.0


def read_ppm(path):
    with open(path, "rb") as f:
        data = f.read()
    # P6 header: magic, width, height, maxval, then one whitespace byte.
    fields, pos = [], 0
    while len(fields) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        fields.append(data[start:pos])
    pos += 1
    w, h = int(fields[1]), int(fields[2])
    return np.frombuffer(data[pos:pos + w * h * 3], np.uint8).reshape(h, w, 3)


def read_rgb8(path, tmp):
    ppm = os.path.join(tmp, "in.ppm")
    subprocess.run(["oiiotool", path, "--ch", "R,G,B", "-d", "uint8", "-o", ppm], check=True,
                   capture_output=True)
    return read_ppm(ppm)


def write_label_png(labels, out_png, tmp):
    H, W = labels.shape
    pgm = os.path.join(tmp, "labels.pgm")
    with open(pgm, "wb") as f:
        f.write(b"P5\n%d %d\n255\n" % (W, H))
        f.write(labels.astype(np.uint8).tobytes())
    subprocess.run(["oiiotool", "--nosoftwareattrib", pgm, "-d", "uint8", "--attrib",
                    "oiio:ColorSpace", "sRGB", "-o", out_png], check=True)
