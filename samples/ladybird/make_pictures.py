#!/usr/bin/python3
# SPDX-License-Identifier: GPL-2.0-or-later
"""Make the README's and docs/walkthrough.md's pictures of the main job (docs/images/).

    bash samples/run_demo.sh                      # -> out/final.png
    build/bin/dfxtool samples/ladybird/ladybird.jpg $(cat samples/ladybird/ladybird_proxy.txt) \
        -o out/stem.exr
    /usr/bin/python3 samples/ladybird/make_pictures.py out

Writes render_demo.jpg (final.png at 1280×800) and, for the crop x 915–2105, y 461–1056 at
900×450: walkthrough_1_proxy_normals.jpg ((N + 1)/2 where the proxy covers the photo, 65 %
over it, in 8-bit sRGB), walkthrough_2_strokes.jpg (material strokes blue, droplet strokes
yellow) and walkthrough_3_final_crop.jpg; walkthrough_4_blade_crop.jpg is final.png's crop
x 300–1300, y 900–1600 (the grass blade) at 900×630. Needs numpy and oiiotool.
"""
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
from dfx_samples import read_ppm, read_rgb8  # noqa: E402

here = os.path.dirname(os.path.abspath(__file__))
images = os.path.join(here, "..", "..", "docs", "images")
out = sys.argv[1] if len(sys.argv) > 1 else "out"
# (cut, resize) of each picture size: the stem crop, the blade crop, the whole frame.
SIZES = {"crop": ("1190x595+915+461", "900x450"), "blade": ("1000x700+300+900", "900x630"),
         "full": ("2560x1600+0+0", "1280x800")}


def jpg(rgb8, name, tmp, size):
    ppm = os.path.join(tmp, "pic.ppm")
    with open(ppm, "wb") as f:
        f.write(b"P6\n%d %d\n255\n" % (rgb8.shape[1], rgb8.shape[0]) + rgb8.tobytes())
    cut, resize = SIZES[size]
    subprocess.run(["oiiotool", "--nosoftwareattrib", ppm, "--cut", cut, "--resize", resize,
                    "--quality", "88", "-o", os.path.join(images, name)], check=True)


def gray(path, tmp):
    pgm = os.path.join(tmp, "g.ppm")
    subprocess.run(["oiiotool", path, "--ch", "0,0,0", "-d", "uint8", "-o", pgm], check=True)
    return read_ppm(pgm)[..., 0]


with tempfile.TemporaryDirectory() as tmp:
    photo = read_rgb8(os.path.join(here, "ladybird.jpg"), tmp)
    final = read_rgb8(os.path.join(out, "final.png"), tmp)
    jpg(final, "render_demo.jpg", tmp, "full")
    jpg(final, "walkthrough_3_final_crop.jpg", tmp, "crop")
    jpg(final, "walkthrough_4_blade_crop.jpg", tmp, "blade")
    # Normals: N in [-1, 1] -> 8-bit (N + 1)/2, no display transform (data).
    ppm = os.path.join(tmp, "n.ppm")
    subprocess.run(["oiiotool", os.path.join(out, "stem.exr"), "--ch", "N.X,N.Y,N.Z", "--mulc",
                    "0.5", "--addc", "0.5", "--clamp:min=0:max=1", "--iscolorspace", "sRGB", "-d",
                    "uint8", "-o", ppm], check=True)
    normals = read_ppm(ppm).astype(np.float64)
    ppm = os.path.join(tmp, "a.ppm")
    subprocess.run(["oiiotool", os.path.join(out, "stem.exr"), "--ch", "A,A,A",
                    "--iscolorspace", "sRGB", "-d", "uint8", "-o", ppm], check=True)
    a = 0.65 * read_ppm(ppm)[..., :1].astype(np.float64) / 255.0
    over = (photo * (1 - a) + normals * a).round().astype(np.uint8)
    jpg(over, "walkthrough_1_proxy_normals.jpg", tmp, "crop")
    strokes = photo.copy()
    strokes[gray(os.path.join(here, "ladybird_materials.png"), tmp) > 0] = (0, 180, 240)
    strokes[gray(os.path.join(here, "ladybird_droplets.png"), tmp) > 0] = (250, 230, 0)
    jpg(strokes, "walkthrough_2_strokes.jpg", tmp, "crop")
print("wrote docs/images/render_demo.jpg and walkthrough_{1,2,3,4}_*.jpg", file=sys.stderr)
