#!/usr/bin/python3
# SPDX-License-Identifier: Apache-2.0
"""Real vs synthetic droplets: measured appearance statistics (issue 12's realism reference).

    /usr/bin/python3 scripts/realism_stats.py PHOTO COMPOSITE DROPLETS.json [--tiles OUT.jpg]

PHOTO is the photo with the real droplets, COMPOSITE the same photo after the droplet chain
(8-bit sRGB, e.g. dfxtool's -o final.png); DROPLETS.json lists the 'real' and 'synthetic'
droplets as ellipses (x, y centre, a, b semi-axes, pixels; samples/raindrops/droplets.json).
Real droplets are measured on PHOTO, synthetic ones on COMPOSITE, both the same way:

- luminance Y = Rec.709 weights of the sRGB-decoded (linear) pixels; both images are
  8-bit sRGB and clip at 1, so they are measured in the same encoding;
- surround S = median Y over the elliptical annulus 1.4-2.0 semi-axes, leaving out every
  labelled droplet's 1.2-semi-axis neighbourhood;
- interior = mean Y over the ellipse / S;
- rim darkness = the darkest of 10 rings of equal normalised radius (0-0.1, ..., 0.9-1.0
  semi-axes), ring mean Y / S;
- highlight peak = max Y over the ellipse / S;
- highlight area = fraction of the ellipse's pixels with Y > 2·S.

Prints a Markdown table (every droplet, then mean ± sd per set). With --tiles, writes a
picture: one column per pair (real k above, synthetic k below), each tile the droplet's
3-semi-axis neighbourhood enlarged 3× (nearest neighbour), for docs/images/.
Needs numpy and oiiotool.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dfx_samples import read_rgb8  # noqa: E402


def luminance(srgb8):
    v = srgb8.astype(np.float64) / 255.0
    lin = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return lin @ np.array([0.2126, 0.7152, 0.0722])


def measure(Y, e, others):
    h, w = Y.shape
    r = 2.2
    x0, x1 = int(max(e["x"] - r * e["a"], 0)), int(min(e["x"] + r * e["a"] + 1, w))
    y0, y1 = int(max(e["y"] - r * e["b"], 0)), int(min(e["y"] + r * e["b"] + 1, h))
    yy, xx = np.mgrid[y0:y1, x0:x1] + 0.5
    rho = np.sqrt(((xx - e["x"]) / e["a"]) ** 2 + ((yy - e["y"]) / e["b"]) ** 2)
    patch = Y[y0:y1, x0:x1]
    near_other = np.zeros(patch.shape, bool)
    for o in others:
        near_other |= ((xx - o["x"]) / (1.2 * o["a"])) ** 2 + ((yy - o["y"]) / (1.2 * o["b"])) ** 2 <= 1
    ring = (rho >= 1.4) & (rho <= 2.0) & ~near_other
    inside = rho <= 1.0
    S = float(np.median(patch[ring]))
    rings = [patch[inside & (rho >= k / 10) & (rho < (k + 1) / 10)] for k in range(10)]
    rim = min(float(v.mean()) for v in rings if v.size)
    vals = patch[inside]
    return {
        "surround": S,
        "interior": float(vals.mean()) / S,
        "rim": rim / S,
        "peak": float(vals.max()) / S,
        "area": float((vals > 2 * S).mean()),
        "pixels": int(vals.size),
    }


def tile(img, e, scale=3):
    h, w = img.shape[:2]
    half = int(round(3 * max(e["a"], e["b"])))
    cx, cy = int(e["x"]), int(e["y"])
    out = np.zeros((2 * half, 2 * half, 3), np.uint8)
    ys, xs = slice(max(cy - half, 0), min(cy + half, h)), slice(max(cx - half, 0), min(cx + half, w))
    piece = img[ys, xs]
    out[:piece.shape[0], :piece.shape[1]] = piece
    return out.repeat(scale, 0).repeat(scale, 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("photo")
    ap.add_argument("composite")
    ap.add_argument("droplets")
    ap.add_argument("--tiles", help="write the side-by-side tiles here (JPEG/PNG)")
    args = ap.parse_args()
    spec = json.load(open(args.droplets))
    real, synth = spec["real"], spec["synthetic"]
    with tempfile.TemporaryDirectory() as tmp:
        photo, comp = read_rgb8(args.photo, tmp), read_rgb8(args.composite, tmp)
        if photo.shape != comp.shape:
            sys.exit("realism_stats: %s is %dx%d, %s is %dx%d" % (
                args.photo, photo.shape[1], photo.shape[0], args.composite, comp.shape[1],
                comp.shape[0]))
        Yp, Yc = luminance(photo), luminance(comp)
        everyone = real + synth
        rows = []
        for name, Y, group in (("real", Yp, real), ("synthetic", Yc, synth)):
            for k, e in enumerate(group):
                others = [o for o in everyone if o is not e]
                rows.append((name, k + 1, e, measure(Y, e, others)))
        keys = ("interior", "rim", "peak", "area")
        print("| droplet | centre | semi-axes (px) | surround Y | interior / surround | "
              "rim darkness | highlight peak | highlight area (> 2× surround) |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for name, k, e, m in rows:
            print("| %s %d | %d, %d | %g × %g | %.3f | %.3f | %.3f | %.2f | %.1f %% |" % (
                name, k, e["x"], e["y"], e["a"], e["b"], m["surround"], m["interior"], m["rim"],
                m["peak"], 100 * m["area"]))
        for name in ("real", "synthetic"):
            ms = [m for n, _, _, m in rows if n == name]
            cells = []
            for key in keys:
                v = np.array([m[key] for m in ms]) * (100 if key == "area" else 1)
                fmt = "%.1f ± %.1f %%" if key == "area" else ("%.2f ± %.2f" if key == "peak" else "%.3f ± %.3f")
                cells.append(fmt % (v.mean(), v.std(ddof=1)))
            print("| **%s, mean ± sd** (%d) | | | | %s |" % (name, len(ms), " | ".join(cells)))
        if args.tiles:
            columns = []
            for er, es in zip(real, synth):
                a, b = tile(photo, er), tile(comp, es)
                side = max(a.shape[0], b.shape[0])
                col = np.full((2 * side + 6, side, 3), 255, np.uint8)
                col[:a.shape[0], :a.shape[1]] = a
                col[side + 6:side + 6 + b.shape[0], :b.shape[1]] = b
                columns.append(col)
            height = max(c.shape[0] for c in columns)
            width = sum(c.shape[1] for c in columns) + 6 * (len(columns) - 1)
            sheet = np.full((height, width, 3), 255, np.uint8)
            x = 0
            for c in columns:
                sheet[:c.shape[0], x:x + c.shape[1]] = c
                x += c.shape[1] + 6
            ppm = os.path.join(tmp, "tiles.ppm")
            with open(ppm, "wb") as f:
                f.write(b"P6\n%d %d\n255\n" % (width, height) + sheet.tobytes())
            subprocess.run(["oiiotool", ppm, "--eraseattrib", "Software", "--quality", "88",
                            "-o", args.tiles], check=True)


if __name__ == "__main__":
    main()
