# SPDX-License-Identifier: Apache-2.0
"""Shared helpers of the dropletfx tests (run by ctest: python/CMakeLists.txt
sets DFX_BUILD_DIR, DFX_SOURCE_DIR, OCIO, DFX_PLUGIN_PATH and PYTHONPATH).

The oracle of the bit-identity tests is dfxtool itself: the same job run by
build/bin/dfxtool, its files compared with Python's pixel for pixel (numpy
array_equal on the stored pixel type, NaN == NaN) and with idiff at zero
tolerance, their channel names and attributes compared too."""

import os
import subprocess

import numpy as np
import OpenImageIO as oiio
import pytest

SOURCE = os.environ["DFX_SOURCE_DIR"]
BUILD = os.environ["DFX_BUILD_DIR"]
DFXTOOL = os.path.join(BUILD, "bin", "dfxtool")
SAMPLES = os.path.join(SOURCE, "samples")


def run_dfxtool(*args, cwd=None, check=True):
    """Run dfxtool; returns the CompletedProcess (stdout and stderr as text)."""
    result = subprocess.run([DFXTOOL, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    if check and result.returncode != 0:
        raise AssertionError("dfxtool failed (%d): %s" % (result.returncode, result.stderr))
    return result


def read_native(path):
    """A file's pixels in their stored type, its spec (OpenImageIO)."""
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, spec.format)
    inp.close()
    assert pixels is not None
    return np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels), spec


def attributes(spec):
    """The attributes, without DateTime (OpenImageIO's EXR writer stamps the
    time of writing on images that carry none) and without the provenance
    dfxtool records as oiiotool does (Software, Exif:ImageHistory: its own
    command line, which a Python run does not have)."""
    return {p.name: p.value for p in spec.extra_attribs
            if p.name not in ("DateTime", "Software", "Exif:ImageHistory")}


def assert_same_image_files(a, b):
    """Two image files hold the same pixels bit for bit (numpy on the stored
    type, and idiff with zero tolerance), the same channel names and the same
    attributes."""
    pa, sa = read_native(a)
    pb, sb = read_native(b)
    assert sa.format == sb.format, (a, b)
    assert tuple(sa.channelnames) == tuple(sb.channelnames)
    assert pa.shape == pb.shape
    assert pa.tobytes() == pb.tobytes(), "%s and %s differ in %d values" % (
        a, b, int(np.sum(~((pa == pb) | (np.isnan(pa) & np.isnan(pb))))))
    assert attributes(sa) == attributes(sb)
    idiff = subprocess.run(["idiff", "-fail", "0", "-warn", "0", str(a), str(b)],
                           capture_output=True, text=True)
    assert idiff.returncode == 0, idiff.stdout + idiff.stderr


def assert_same_bits(image, path):
    """A dropletfx.Image in memory equals a float file bit for bit, channel by
    channel name (OpenEXR stores channels sorted by name)."""
    pixels, spec = read_native(path)
    names = list(spec.channelnames)
    assert sorted(image.channels) == sorted(names)
    assert image.pixels.dtype == pixels.dtype
    for c, name in enumerate(image.channels):
        got = np.ascontiguousarray(image.pixels[..., c])
        want = np.ascontiguousarray(pixels[..., names.index(name)])
        assert got.tobytes() == want.tobytes(), "channel %s of %s differs" % (name, path)


@pytest.fixture(scope="session")
def dfx():
    import dropletfx
    return dropletfx
