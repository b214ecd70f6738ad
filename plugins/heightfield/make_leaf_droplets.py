#!/usr/bin/python3
# SPDX-License-Identifier: Apache-2.0
"""Draw the droplet strokes for samples/photo/leaf.jpg (1920x1200).

Writes samples/photo/leaf_droplets.png: one channel, binary (0 / 255), white =
droplet. 44 resting droplets of radius 8-40 px: ellipses slightly stretched
along the leaf's veins (which run from lower left to upper right, about 55 deg
above the horizontal), a few merged pairs (two overlapping discs, the way
neighbouring drops coalesce), at least 6 px apart and 60 px from the border.
Deterministic (seed 7). Run: /usr/bin/python3 plugins/heightfield/make_leaf_droplets.py
"""
import os
import subprocess
import tempfile

import numpy as np

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
out_png = os.path.join(root, "samples", "photo", "leaf_droplets.png")
W, H = 1920, 1200


def main():
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64) + 0.5
    mask = np.zeros((H, W), dtype=bool)
    placed = []  # (cx, cy, extent)
    vein = np.deg2rad(-55.0)  # image y grows downwards
    attempts = 0
    while len(placed) < 44 and attempts < 20000:
        attempts += 1
        # Radius distribution: many small, some large (8-40 px).
        r = 8.0 + 32.0 * rng.uniform() ** 1.8
        cx, cy = rng.uniform(60 + r, W - 60 - r), rng.uniform(60 + r, H - 60 - r)
        merged = rng.uniform() < 0.15 and r > 12
        extent = r * (1.9 if merged else 1.25)
        if any(np.hypot(cx - px, cy - py) < extent + pe + 6 for px, py, pe in placed):
            continue
        placed.append((cx, cy, extent))
        stretch = rng.uniform(1.0, 1.25)
        t = vein + rng.normal(0, 0.2)
        u = (xx - cx) * np.cos(t) + (yy - cy) * np.sin(t)
        v = -(xx - cx) * np.sin(t) + (yy - cy) * np.cos(t)
        mask |= (u / (r * stretch)) ** 2 + (v / (r / stretch)) ** 2 <= 1.0
        if merged:
            ox, oy = 0.9 * r * np.cos(t + 0.6), 0.9 * r * np.sin(t + 0.6)
            mask |= (xx - cx - ox) ** 2 + (yy - cy - oy) ** 2 <= (0.7 * r) ** 2
    with tempfile.TemporaryDirectory() as tmp:
        pgm = os.path.join(tmp, "strokes.pgm")
        with open(pgm, "wb") as f:
            f.write(b"P5 %d %d 255\n" % (W, H))
            f.write((mask * 255).astype(np.uint8).tobytes())
        subprocess.run(["oiiotool", pgm, "--attrib", "oiio:ColorSpace", "sRGB", "-o", out_png], check=True)
    print(f"{out_png}: {len(placed)} droplets, {int(mask.sum())} stroke pixels")


if __name__ == "__main__":
    main()
