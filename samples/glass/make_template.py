#!/usr/bin/python3
# SPDX-License-Identifier: Apache-2.0
# Draws the GlassTemplate sample template (paper Fig. 14(a) in spirit): a
# fogged pane (black) with three stylised trees. The middle tree's canopy and
# the ground are grey (drawn with droplets), its trunk and the two side trees
# are white (clear glass), a grey trunk on each side tree. Hard edges only (no
# antialiasing): intermediate values at a black/white edge would read as grey.
#
#   /usr/bin/python3 samples/glass/make_template.py [width height] > writes tree_template.png
import os
import sys
import zlib
import struct

import numpy as np
from scipy import ndimage

BLACK, GREY, WHITE = 0, 128, 255


def write_png(path, gray):
    """8-bit greyscale PNG with zlib only (no imaging library needed)."""
    h, w = gray.shape
    raw = b"".join(b"\x00" + gray[y].tobytes() for y in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def main():
    w, h = (int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) == 3 else (1280, 853)
    img = np.full((h, w), BLACK, np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    X, Y = (xx + 0.5) / w, (yy + 0.5) / h  # unit coordinates, y down
    aspect = w / h

    def disc(cx, cy, r):  # r in units of the height
        return ((X - cx) * aspect) ** 2 + (Y - cy) ** 2 <= r * r

    def trunk(cx, top, bottom, half_top, half_bottom):  # tapered, widths in units of the width
        t = np.clip((Y - top) / (bottom - top), 0, 1)
        half = half_top + (half_bottom - half_top) * t
        return (Y >= top) & (Y <= bottom) & (np.abs(X - cx) <= half)

    def branch(x0, y0, x1, y1, half):  # a thick segment, half-width in units of the height
        px, py = (X - x0) * aspect, Y - y0
        dx, dy = (x1 - x0) * aspect, y1 - y0
        t = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0, 1)
        return (px - t * dx) ** 2 + (py - t * dy) ** 2 <= half * half

    # Ground: a grey hill band.
    ground = Y > 0.86 + 0.03 * np.cos(2 * np.pi * X * 1.3)
    img[ground] = GREY

    # Middle tree: grey canopy of overlapping discs, white trunk and branches.
    canopy = np.zeros_like(ground)
    for cx, cy, r in [(0.50, 0.30, 0.20), (0.40, 0.40, 0.15), (0.60, 0.40, 0.15),
                      (0.45, 0.22, 0.13), (0.56, 0.22, 0.13), (0.50, 0.47, 0.12)]:
        canopy |= disc(cx, cy, r)
    img[canopy] = GREY
    img[trunk(0.50, 0.40, 0.92, 0.012, 0.030)] = WHITE
    for b in [(0.50, 0.55, 0.42, 0.40, 0.012), (0.50, 0.50, 0.59, 0.36, 0.011),
              (0.50, 0.45, 0.46, 0.27, 0.009)]:
        img[branch(*b)] = WHITE

    # Side trees: white canopies (clear glass), grey trunks.
    for cx, cy, r, scale in [(0.16, 0.42, 0.13, 0.8), (0.84, 0.46, 0.11, 0.7)]:
        side = disc(cx, cy, r) | disc(cx - 0.04 * scale, cy + 0.07, r * 0.75) | disc(cx + 0.045 * scale, cy + 0.06, r * 0.7)
        img[side] = WHITE
        img[trunk(cx, cy + 0.08, 0.93, 0.008 * scale, 0.02 * scale)] = GREY

    # No grey slivers narrower than 3 px (where branches cut the canopy): they
    # would be reassigned by GlassTemplate's grey_min_width with a warning.
    grey = img == GREY
    sliver = grey & ~ndimage.binary_opening(grey, structure=np.ones((3, 3)))
    img[sliver] = WHITE

    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tree_template.png")
    write_png(out, img)
    print(out, w, h)


if __name__ == "__main__":
    main()
