#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Draw the stroke images of raindrops.jpg for the realism reference (scripts/realism_stats.py).

Run from anywhere with Debian's python (numpy) and oiiotool on PATH:
    /usr/bin/python3 samples/raindrops/make_raindrops_strokes.py

Reads droplets.json (the hand-labelled real droplets and the synthetic sites) and writes
- raindrops_droplets.png: white filled ellipses at the 'synthetic' entries (--heightfield);
- raindrops_materials.png (plugins/strokesolve/README.md encoding): label 1 = the leaf,
  lit. 60 px long, 5 px wide strokes along the veins (direction (1, -0.72), measured on the
  photo) on a 70 px grid over the main leaf — x >= 420, y >= 560, at least 60 px inside its
  right edge (the line from (1450, 500) to (1000, 1190)) — and at least 1.6 semi-axes away
  from every labelled droplet, real or synthetic.
- raindrops_real_mask.png: the 'real' ellipses, value = index + 1 (1..6), 0 elsewhere.
"""
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import ellipse as ellipse_mask, pixel_centres, write_label_png  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
W, H = 1920, 1200
spec = json.load(open(os.path.join(here, "droplets.json")))
yy, xx = pixel_centres(W, H)


def ellipse(e, scale=1.0):
    return ellipse_mask(xx, yy, e["x"], e["y"], scale * e["a"], scale * e["b"])


droplets = np.zeros((H, W), np.uint8)
for e in spec["synthetic"]:
    droplets[ellipse(e)] = 255
real = np.zeros((H, W), np.uint8)
for k, e in enumerate(spec["real"]):
    real[ellipse(e)] = k + 1

keep_out = np.zeros((H, W), bool)
for e in spec["real"] + spec["synthetic"]:
    keep_out |= ellipse(e, 1.6)
edge_x = 1450 - (yy - 500) * (450.0 / 690.0)
leaf = (xx >= 420) & (yy >= 560) & (xx <= edge_x - 60)
u = np.array([1.0, -0.72]) / np.hypot(1.0, 0.72)
materials = np.zeros((H, W), np.uint8)
for cy in range(590, H - 40, 70):
    for cx in range(450, W - 40, 70):
        along = (xx - cx) * u[0] + (yy - cy) * u[1]
        across = -(xx - cx) * u[1] + (yy - cy) * u[0]
        stroke = (np.abs(along) <= 30) & (np.abs(across) <= 2.5)
        if not (stroke & leaf).any():
            continue
        if (stroke & ~leaf).any() or (stroke & keep_out).any():
            continue
        materials[stroke] = 1


with tempfile.TemporaryDirectory() as tmp:
    write_label_png(droplets, os.path.join(here, "raindrops_droplets.png"), tmp)
    write_label_png(materials, os.path.join(here, "raindrops_materials.png"), tmp)
    write_label_png(real, os.path.join(here, "raindrops_real_mask.png"), tmp)
print("wrote raindrops_droplets.png, raindrops_materials.png (%d stroke pixels), "
      "raindrops_real_mask.png" % int((materials > 0).sum()))
