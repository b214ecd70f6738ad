#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Draw the material-stroke image leaf_materials.png for leaf.jpg.

Run from anywhere with Debian's python (numpy + scipy) and oiiotool on PATH:
    /usr/bin/python3 samples/photo/make_leaf_materials.py

Encoding (plugins/strokesolve/README.md): one channel, label = round(value*255);
1 = material 1 (the green leaf blade) lit by the sun, 129 = material 1 in shadow.

How the strokes are placed: the photo's luminance is smoothed (Gaussian, sigma 6 px) and
the local band direction (along the veins) is taken from the structure tensor. On a grid
of seed points every 200 px, a short stroke (80 px long, 7 px wide) is drawn along the
band direction through the brightest pixel within 40 px (label 1: the bright blade
between veins). On every third seed a second stroke goes through the darkest pixel
within 40 px (label 129: the darker pleat valleys, taken as the same material out of
the direct light). Strokes stay 60 px away from the border, on pixels the proxy in
leaf_proxy.txt covers fully.
"""
import os
import subprocess
import sys
import tempfile

import numpy as np
from scipy import ndimage

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import read_ppm, write_label_png  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
photo = os.path.join(here, "leaf.jpg")
out_png = os.path.join(here, "leaf_materials.png")


with tempfile.TemporaryDirectory() as tmp:
    ppm = os.path.join(tmp, "leaf.ppm")
    subprocess.run(["oiiotool", photo, "-d", "uint8", "-o", ppm], check=True)
    rgb = read_ppm(ppm).astype(np.float64) / 255.0
    h, w = rgb.shape[:2]
    lum = ndimage.gaussian_filter(rgb @ np.array([0.2126, 0.7152, 0.0722]), 6.0)

    # Structure tensor: the band direction is the eigenvector of the smaller eigenvalue.
    gy, gx = np.gradient(lum)
    jxx = ndimage.gaussian_filter(gx * gx, 25.0)
    jxy = ndimage.gaussian_filter(gx * gy, 25.0)
    jyy = ndimage.gaussian_filter(gy * gy, 25.0)
    gradient_angle = 0.5 * np.arctan2(2 * jxy, jxx - jyy)
    band_angle = gradient_angle + np.pi / 2

    labels = np.zeros((h, w), np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    margin, spacing, search, half_length, half_width = 60, 200, 40, 40, 3.5

    def draw(cx, cy, value):
        a = band_angle[cy, cx]
        ux, uy = np.cos(a), np.sin(a)
        x0, x1 = max(cx - 80, 0), min(cx + 81, w)
        y0, y1 = max(cy - 80, 0), min(cy + 81, h)
        dx, dy = xx[y0:y1, x0:x1] - cx, yy[y0:y1, x0:x1] - cy
        along, across = dx * ux + dy * uy, -dx * uy + dy * ux
        inside = (np.abs(along) <= half_length) & (np.abs(across) <= half_width)
        inside &= (xx[y0:y1, x0:x1] >= margin) & (xx[y0:y1, x0:x1] < w - margin)
        inside &= (yy[y0:y1, x0:x1] >= margin) & (yy[y0:y1, x0:x1] < h - margin)
        labels[y0:y1, x0:x1][inside] = value

    count = 0
    for sy in range(margin + 60, h - margin - 59, spacing):
        for sx in range(margin + 60, w - margin - 59, spacing):
            window = lum[sy - search:sy + search + 1, sx - search:sx + search + 1]
            by, bx = np.unravel_index(np.argmax(window), window.shape)
            draw(sx - search + bx, sy - search + by, 1)
            if count % 3 == 0:
                dy_, dx_ = np.unravel_index(np.argmin(window), window.shape)
                draw(sx - search + dx_, sy - search + dy_, 129)
            count += 1

    write_label_png(labels, out_png, tmp)
    print("wrote", out_png, ":", int((labels == 1).sum()), "lit and",
          int((labels == 129).sum()), "shadow stroke pixels", file=sys.stderr)
