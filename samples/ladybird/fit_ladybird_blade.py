#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Fit the face-on part of the grass blade in the lower left of ladybird.jpg and write its
mask, ladybird_blade_mask.png (white = the blade), for `--proxymask` on a plane proxy.

Run from anywhere with Debian's python (numpy) and oiiotool on PATH:
    /usr/bin/python3 samples/ladybird/fit_ladybird_blade.py

Below y = 1170 the blade is a flat, lit band crossing the frame's bottom edge; its two edges
are nearly straight there (above it the blade twists edge-on towards the node). Per row y
(every 10 px from 1170 to 1590), along the row's luminance (Rec. 709 weights of the 8-bit
sRGB values), the blade is the longest run brighter than 0.62; each edge is then the
crossing of the half-way level between the median of the 12 px outside the run and the
median of the 12 px inside it (the 50 % point of a blurred step: the edge itself, however
soft). A line x = x0 + s·(y − 1400) is fitted to each edge, rows more than 3 MADs off left
out, and the mask is the band between the two lines, inset by `INSET` px (the droplets
stay clear of the blurred edge, and a stroke never sits on a partly covered pixel), from
y = 1170 to the frame's bottom.
"""
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import pixel_centres, read_rgb8, write_label_png  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
W, H = 2560, 1600
TOP, INSET = 1170, 6


def longest_run(mask):
    best, start = (0, -1, -1), None
    for i, m in enumerate(np.append(mask, False)):
        if m and start is None:
            start = i
        elif not m and start is not None:
            best = max(best, (i - start, start, i - 1))
            start = None
    return best[1], best[2]


def crossing(row, a, b):
    """x (pixel centres) where row crosses the level half-way between row[a] and row[b]."""
    lo, hi = row[a], row[b]
    half = 0.5 * (lo + hi)
    step = 1 if b > a else -1
    for x in range(a, b, step):
        if (row[x] - half) * (row[x + step] - half) <= 0 and row[x] != row[x + step]:
            return x + 0.5 + step * (half - row[x]) / (row[x + step] - row[x])
    return None


def robust_line(ys, xs):
    ys, xs = np.asarray(ys, float), np.asarray(xs, float)
    keep = np.ones(len(ys), bool)
    for _ in range(3):
        A = np.stack([np.ones(keep.sum()), ys[keep] - 1400.0], 1)
        coef = np.linalg.lstsq(A, xs[keep], rcond=None)[0]
        res = xs - (coef[0] + coef[1] * (ys - 1400.0))
        mad = np.median(np.abs(res[keep] - np.median(res[keep])))
        keep = np.abs(res) <= 3 * 1.4826 * max(mad, 0.5)
    rms = float(np.sqrt(np.mean(res[keep] ** 2)))
    return coef, int(keep.sum()), rms


with tempfile.TemporaryDirectory() as tmp:
    rgb = read_rgb8(os.path.join(here, "ladybird.jpg"), tmp).astype(float) / 255.0
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
    rows, left, right = [], [], []
    for y in range(TOP, H, 10):
        row = lum[y, 400:1300]
        s, e = longest_run(row > 0.62)
        if e - s < 100:
            continue
        out_l, in_l = max(s - 12, 0), s + 12
        out_r, in_r = min(e + 12, len(row) - 1), e - 12
        xl = crossing(np.convolve(row, np.ones(3) / 3, "same"), out_l, in_l)
        xr = crossing(np.convolve(row, np.ones(3) / 3, "same"), out_r, in_r)
        if xl is None or xr is None:
            continue
        rows.append(y)
        left.append(400 + xl)
        right.append(400 + xr)
    (l0, ls), nl, rl = robust_line(rows, left)
    (r0, rs), nr, rr = robust_line(rows, right)
    print("left edge:  x = %.1f %+.4f (y - 1400), %d of %d rows, rms %.2f px" % (l0, ls, nl, len(rows), rl))
    print("right edge: x = %.1f %+.4f (y - 1400), %d of %d rows, rms %.2f px" % (r0, rs, nr, len(rows), rr))
    print("width at y = 1400: %.0f px; centre line x = %.1f %+.4f (y - 1400)"
          % (r0 - l0, 0.5 * (l0 + r0), 0.5 * (ls + rs)))
    yy, xx = pixel_centres(W, H)
    inside = (xx >= l0 + ls * (yy - 1400) + INSET) & (xx <= r0 + rs * (yy - 1400) - INSET)
    inside &= yy >= TOP
    mask = np.where(inside, 255, 0).astype(np.uint8)
    write_label_png(mask, os.path.join(here, "ladybird_blade_mask.png"), tmp)
print("wrote ladybird_blade_mask.png (%d pixels)" % int(inside.sum()), file=sys.stderr)
