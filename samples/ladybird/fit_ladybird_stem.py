#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Fit the cylinder of ladybird_proxy.txt to the stem's two edges in ladybird.jpg; prints the fit.

Run from anywhere with Debian's python (numpy + scipy) and oiiotool on PATH:
    /usr/bin/python3 samples/ladybird/fit_ladybird_stem.py

Per column every 10 px over x 1020–1960 (the ladybird and its legs, x 1660–1930, left out),
on the luminance (Rec. 709 weights on the 8-bit values) smoothed by a Gaussian of σ = 2 px,
within ±90 px of a first guess of the axis (y = 0.4175·x + 162.3):
- the upper edge: the strongest rising step going down (the lit top against the darker
  meadow above it: the half-rise point of a blurred step);
- the lower edge: the first local minimum below the brightest pixel within 110 px under
  the upper edge, i.e. the end of the fall (the underside, lit only by the meadow, is
  darkest at its limb; below it the meadow is lighter again).
The centre line (upper + lower)/2 gets a least-squares line (refitted three times without
the columns more than 3 median absolute deviations + 1 px off it: the bend at the node), the half-width (lower −
upper)/2 a least-squares fit of the proxy's perspective taper, radius·d0/((1 − u)·d0 +
u·d1) (u from 0 at p0 to 1 at p1, depths of ladybird_proxy.txt), i.e. `radius` in pixels
at p0's depth. p0 and p1 are the line at x = 1000 and x = 1980.
"""
import os
import sys
import tempfile

import numpy as np
from scipy import ndimage

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import read_rgb8  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
X0, X1 = 1000.0, 1980.0
D0, D1 = 0.18, 0.15  # depth at p0 (far, left) and p1 (near): ladybird_proxy.txt

with tempfile.TemporaryDirectory() as tmp:
    rgb = read_rgb8(os.path.join(here, "ladybird.jpg"), tmp).astype(np.float64)
lum = ndimage.gaussian_filter(rgb @ np.array([0.2126, 0.7152, 0.0722]), 2.0)

rows = []
for x in range(1020, 1961, 10):
    if 1660 < x < 1930:
        continue
    guess = 0.4175 * x + 162.3
    y0 = int(guess) - 90
    profile = lum[y0:y0 + 181, x]
    upper = y0 + int(np.argmax(np.diff(profile))) + 0.5  # between the two samples
    below = lum[int(upper):int(upper) + 110, x]
    peak = int(np.argmax(below))
    falling = np.diff(below[peak:]) < 0
    first_min = peak + (int(np.argmin(falling)) if not falling.all() else len(falling))
    lower = int(upper) + first_min + 0.5  # pixel centre
    rows.append((x + 0.5, upper, lower))
rows = np.array(rows)
x, upper, lower = rows.T
centre, half = (upper + lower) / 2, (lower - upper) / 2
# Robust line: refit without the columns more than 3 median absolute deviations off.
keep = np.ones(len(x), bool)
for _ in range(3):
    slope, intercept = np.polyfit(x[keep], centre[keep], 1)
    off = np.abs(centre - slope * x - intercept)
    keep = off <= 3 * np.median(off) + 1.0
print("kept %d of %d columns" % (keep.sum(), len(x)))
rows, x, upper, lower, centre, half = rows[keep], x[keep], upper[keep], lower[keep], centre[keep], half[keep]
u = (x - X0) / (X1 - X0)
taper = D0 / ((1 - u) * D0 + u * D1)
radius = float(np.sum(half * taper) / np.sum(taper * taper))
print("columns %d; centre line y = %.4f x + %.1f (rms %.1f px); half-width %.1f-%.1f px, "
      "radius at p0 %.1f px (rms %.1f px)" % (
          len(x), slope, intercept, np.sqrt(np.mean((centre - slope * x - intercept) ** 2)),
          half.min(), half.max(), radius, np.sqrt(np.mean((half - radius * taper) ** 2))))
for xi, ui, li in rows[::8]:
    print("  x %6.1f  upper %6.1f  lower %6.1f  centre %6.1f  half-width %5.1f" % (
        xi, ui, li, (ui + li) / 2, (li - ui) / 2))
print("--proxy:shape=cylinder:hfov=27:depth=%g:depth1=%g:p0=%d,%d:p1=%d,%d:radius=%d" % (
    D0, D1, X0, round(slope * X0 + intercept), X1, round(slope * X1 + intercept), round(radius)))
