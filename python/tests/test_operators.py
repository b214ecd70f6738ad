# SPDX-License-Identifier: Apache-2.0
"""Operators and settings the demo chain leaves out, each against dfxtool bit
for bit: GlassTemplate on the sample template (its two outputs), every
ProxyGeometry shape, StrokeToHeightfield's literal profile, Hanging without a
mesh list below it, and diffcomp's identity. Oracle: the same command in
dfxtool, its files compared with Python's results (conftest)."""

import os

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import SAMPLES, assert_same_bits, assert_same_image_files, run_dfxtool


@pytest.fixture(scope="module")
def background(tmp_path_factory):
    # The GlassTemplate CLI case's background (tests/cli/glasstemplate_sample.sh), 480x320.
    d = tmp_path_factory.mktemp("glass")
    src = oiio.ImageBuf(os.path.join(SAMPLES, "glass", "storm.jpg"))
    small = oiio.ImageBufAlgo.resize(src, roi=oiio.ROI(0, 480, 0, 320, 0, 1, 0, 3))
    assert small.write(str(d / "bg.jpg"))
    return d / "bg.jpg"


def test_glasstemplate(dfx, background, tmp_path):
    template = os.path.join(SAMPLES, "glass", "tree_template.png")
    run_dfxtool("--threads", "2", template, background,
                "--glasstemplate:radius=1.5,5:fog_blur=15",
                "-o", tmp_path / "passes.exr", "--pop", "-o", tmp_path / "final.exr",
                "-o", tmp_path / "final.png")
    with pytest.warns(dfx.DropletFXWarning, match="resampled"):
        result = dfx.glasstemplate(template, str(background), radius=(1.5, 5), fog_blur=15,
                                   nthreads=2)
    assert result._fields == ("final", "passes")
    assert_same_bits(result.final, tmp_path / "final.exr")
    assert_same_bits(result.passes, tmp_path / "passes.exr")
    result.final.write(str(tmp_path / "py.png"))
    assert_same_image_files(tmp_path / "final.png", tmp_path / "py.png")


PROXIES = {
    "plane": {"shape": "plane", "tilt": 30, "yaw": -10, "depth": 0.4},
    "cylinder": {"shape": "cylinder", "p0": (10, 20), "p1": (150, 100), "radius": 40},
    "spindle": {"shape": "spindle", "p0": (20, 60), "p1": (140, 60), "radius": 30,
                "exponent": 0.7},
    "sphere": {"shape": "sphere", "center": (80, 55), "radius": 45, "hfov": 30, "pitch": 10},
}


def command(verb, params):
    def text(v):
        return ",".join(map(str, v)) if isinstance(v, tuple) else str(v)
    return "--" + verb + "".join(":%s=%s" % (k, text(v)) for k, v in params.items())


@pytest.mark.parametrize("shape", sorted(PROXIES))
def test_proxy_shapes(dfx, tmp_path, shape):
    photo = tmp_path / "photo.exr"
    dfx.write(dfx.Image(np.full((110, 160, 3), 0.25, np.float32)), str(photo))
    run_dfxtool(photo, command("proxy", PROXIES[shape]), "-o", tmp_path / "proxy.exr")
    proxy = dfx.proxy(str(photo), **PROXIES[shape])
    assert proxy.channels == ("N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A")
    assert proxy.pixels[..., 6].max() > 0.5  # the shape covers part of the image
    assert_same_bits(proxy, tmp_path / "proxy.exr")


def test_heightfield_literal_and_hanging_alone(dfx, tmp_path):
    strokes = os.path.join(SAMPLES, "photo", "leaf_droplets.png")
    run_dfxtool(strokes, "--heightfield:profile=literal:n=2:sigma=0", "-o", tmp_path / "hf.exr")
    hf = dfx.heightfield(strokes, profile="literal", n=2, sigma=0)
    assert_same_bits(hf, tmp_path / "hf.exr")
    # Hanging with nothing below the proxy: a new mesh list.
    proxy_cmd = open(os.path.join(SAMPLES, "photo", "leaf_proxy.txt")).read().strip()
    placements = os.path.join(SAMPLES, "photo", "leaf_hanging.json")
    photo = os.path.join(SAMPLES, "photo", "leaf.jpg")
    run_dfxtool(photo, proxy_cmd, "--hanging", placements, "-o", tmp_path / "hanging.ply")
    verb, modifiers = dfx.parse_command(proxy_cmd)
    meshes = dfx.hanging(dfx.op(verb, [photo], params=modifiers), placements=placements)
    meshes.write(str(tmp_path / "py.ply"))
    assert open(tmp_path / "py.ply", "rb").read() == open(tmp_path / "hanging.ply", "rb").read()
    assert len(meshes) == 5


def test_diffcomp_identity_passes_the_photo(dfx):
    photo = dfx.Image(np.random.default_rng(1).random((8, 9, 3), dtype=np.float32))
    zero = dfx.Image(np.zeros((8, 9, 1), np.float32), channels=["A"], data=True)
    same = dfx.Image(np.full((8, 9, 3), 0.5, np.float32))
    out = dfx.diffcomp(photo, same, same, zero)
    assert out.pixels.tobytes() == photo.pixels.tobytes()
