#!/usr/bin/python3
# SPDX-License-Identifier: Apache-2.0
"""Write the scipy reference for the StrokeToHeightfield EDT test.

Oracle: scipy.ndimage.distance_transform_edt (Debian 12 python3-scipy), an
independent implementation of the exact Euclidean distance transform. Our
convention (docs/design.md §5) counts the image border as background, so the mask
is padded with a one-pixel zero frame before the transform and cropped after.

Output (little endian): b"DFXEDT01", int32 width, int32 height,
uint8 mask[height*width] (row-major, 1 = stroke), float64 distance[height*width].

Usage: /usr/bin/python3 scripts/edt_reference.py tests/heightfield/data/edt_reference.bin
"""
import struct
import sys

import numpy as np
from scipy import ndimage


def stroke_image(width=256, height=192, seed=4):
    """Random ellipses and thick line strokes, some touching the border."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64) + 0.5
    mask = np.zeros((height, width), dtype=bool)
    for _ in range(40):
        cx, cy = rng.uniform(-10, width + 10), rng.uniform(-10, height + 10)
        a, b = rng.uniform(2, 30), rng.uniform(2, 30)
        t = rng.uniform(0, np.pi)
        u = (xx - cx) * np.cos(t) + (yy - cy) * np.sin(t)
        v = -(xx - cx) * np.sin(t) + (yy - cy) * np.cos(t)
        mask |= (u / a) ** 2 + (v / b) ** 2 <= 1.0
    for _ in range(8):
        x0, y0, x1, y1 = rng.uniform(0, width), rng.uniform(0, height), rng.uniform(0, width), rng.uniform(0, height)
        r = rng.uniform(0.6, 4)
        dx, dy = x1 - x0, y1 - y0
        s = np.clip(((xx - x0) * dx + (yy - y0) * dy) / (dx * dx + dy * dy), 0, 1)
        mask |= (xx - x0 - s * dx) ** 2 + (yy - y0 - s * dy) ** 2 <= r * r
    # A few holes and single pixels.
    mask &= rng.uniform(size=mask.shape) > 0.01
    mask |= rng.uniform(size=mask.shape) > 0.995
    return mask


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "tests/heightfield/data/edt_reference.bin"
    mask = stroke_image()
    padded = np.pad(mask, 1, constant_values=False)
    distance = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    height, width = mask.shape
    with open(out, "wb") as f:
        f.write(b"DFXEDT01")
        f.write(struct.pack("<ii", width, height))
        f.write(mask.astype(np.uint8).tobytes())
        f.write(distance.astype("<f8").tobytes())
    print(f"{out}: {width}x{height}, {int(mask.sum())} stroke pixels, max distance {distance.max():.4f}")


if __name__ == "__main__":
    main()
