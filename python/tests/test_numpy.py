# SPDX-License-Identifier: Apache-2.0
"""numpy arrays and OpenImageIO.ImageBufs in and out: channel names, colour
tags and pixel types survive the round trips; numpy inputs are converted as
dfxtool converts the same pixels read from a file; ROI and nthreads; mesh
lists as numpy views, OBJ/PLY read and write.

Oracles: dfxtool (files it writes and results it computes), the composite's
closed form I_f = M*I_aug + (1-M)*(I_aug + I - I_naug) (README, DifferentialComposite)
evaluated in numpy, and the crop of a whole-image result for an ROI."""

import filecmp
import os

import numpy as np
import OpenImageIO as oiio
import pytest

from conftest import SAMPLES, assert_same_bits, read_native, run_dfxtool

rng = np.random.default_rng(15)


def rgb(h=6, w=5):
    return rng.random((h, w, 3), dtype=np.float32)


def test_data_image_round_trip_keeps_channel_names(dfx):
    pixels = rng.random((4, 6, 7), dtype=np.float32)
    names = ["N.X", "N.Y", "N.Z", "P.X", "P.Y", "P.Z", "A"]
    image = dfx.Image(pixels, channels=names, data=True, metadata={"dfx:hfov": 40.0})
    assert image.is_data and image.colorspace is None and image.alpha_channel == -1
    buf = image.to_imagebuf()
    assert isinstance(buf, oiio.ImageBuf)
    assert tuple(buf.spec().channelnames) == tuple(names)
    assert buf.spec().getattribute("dfx:ColorSpace") == "data"
    assert buf.spec().getattribute("dfx:hfov") == 40.0
    back = dfx.Image.from_imagebuf(buf)
    assert back.is_data and back.channels == tuple(names)
    assert back.pixels.tobytes() == pixels.tobytes()
    assert np.array_equal(back.to_numpy(), pixels)


def test_colour_tags_round_trip_as_dfxtool_writes_them(dfx, tmp_path):
    # dfxtool's EXR tags for an acescg image are the oracle for the ImageBuf's.
    pixels = rgb()
    dfx.write(dfx.Image(pixels), str(tmp_path / "in.exr"))
    run_dfxtool(tmp_path / "in.exr", "--iscolorspace", "acescg", "-o", tmp_path / "out.exr")
    _, spec = read_native(tmp_path / "out.exr")
    image = dfx.Image(pixels, channels=["R", "G", "B"], colorspace="acescg")
    buf = image.to_imagebuf()
    for tag in ("colorInteropID", "dfx:ColorSpace"):
        assert buf.spec().getattribute(tag) == spec.getattribute(tag), tag
    # (OIIO 2.4 drops oiio:ColorSpace on EXR write: README, Colour.)
    assert buf.spec().getattribute("oiio:ColorSpace") == "acescg"
    assert np.allclose(buf.spec().getattribute("chromaticities"),
                       spec.getattribute("chromaticities"), rtol=0, atol=0)
    back = dfx.Image.from_imagebuf(buf)
    assert back.colorspace == "acescg" and back.channels == ("R", "G", "B")
    assert back.pixels.tobytes() == pixels.tobytes()
    # And a file Python writes reads back with the same tag.
    image.write(str(tmp_path / "py.exr"))
    assert dfx.read(str(tmp_path / "py.exr")).colorspace == "acescg"


def test_uint8_numpy_is_converted_like_dfxtool_reads_a_png(dfx, tmp_path):
    # 8-bit pixels without a tag are sRGB, for a file and for an array alike.
    pixels = rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)
    out = oiio.ImageOutput.create(str(tmp_path / "in.png"))
    out.open(str(tmp_path / "in.png"), oiio.ImageSpec(5, 6, 3, "uint8"))
    out.write_image(pixels)
    out.close()
    zero = np.zeros((6, 5, 1), np.float32)
    dfx.write(dfx.Image(zero, channels=["A"], data=True), str(tmp_path / "m.exr"))
    png = str(tmp_path / "in.png")
    run_dfxtool(png, png, png, tmp_path / "m.exr", "--diffcomp", "-o", tmp_path / "dfxtool.exr")
    image = dfx.Image(pixels)
    assert image.colorspace == "sRGB" and image.format == "uint8"
    result = dfx.diffcomp(image, image, image, dfx.Image(zero, channels=["A"], data=True))
    assert result.colorspace == "lin_rec709"
    assert_same_bits(result, tmp_path / "dfxtool.exr")


def test_imagebuf_in_imagebuf_out(dfx):
    I, A, N = rgb(), rgb(), rgb()
    M = rng.random((6, 5, 1), dtype=np.float32)
    bufs = [dfx.Image(x).to_imagebuf() for x in (I, A, N)]
    mbuf = dfx.Image(M, channels=["A"], data=True).to_imagebuf()
    out = dfx.diffcomp(*bufs, mbuf)
    assert isinstance(out, oiio.ImageBuf)
    got = out.get_pixels(oiio.FLOAT).reshape(6, 5, 3)
    expected = M * A + (1 - M) * (A + I - N)
    assert np.allclose(got, expected, rtol=0, atol=1e-6)
    assert out.spec().getattribute("dfx:ColorSpace") == "lin_rec709"
    as_image = dfx.diffcomp(*bufs, mbuf, output="image")
    assert isinstance(as_image, dfx.Image)
    assert np.array_equal(as_image.pixels, got)


def test_roi_and_nthreads(dfx):
    I, A, N = rgb(40, 30), rgb(40, 30), rgb(40, 30)
    M = dfx.Image(rng.random((40, 30, 1), dtype=np.float32), channels=["A"], data=True)
    whole = dfx.diffcomp(I, A, N, M, nthreads=1)
    two = dfx.diffcomp(I, A, N, M, nthreads=2)
    assert whole.pixels.tobytes() == two.pixels.tobytes()
    roi = oiio.ROI(3, 17, 5, 29)
    part = dfx.diffcomp(I, A, N, M, roi=roi, nthreads=2)
    assert (part.x, part.y, part.width, part.height) == (3, 5, 14, 24)
    assert part.pixels.tobytes() == np.ascontiguousarray(whole.pixels[5:29, 3:17]).tobytes()
    part_tuple = dfx.diffcomp(I, A, N, M, roi=(3, 17, 5, 29))
    assert part_tuple.pixels.tobytes() == part.pixels.tobytes()


def test_operator_output_channels_and_numpy_views(dfx):
    strokes = np.zeros((30, 40), np.float32)
    strokes[8:22, 10:30] = 1
    hf = dfx.heightfield(dfx.Image(strokes, data=True))
    assert hf.channels == ("height", "label") and hf.is_data
    assert hf.pixels.shape == (30, 40, 2) and hf.pixels.dtype == np.float32
    assert not hf.pixels.flags.writeable
    assert hf.metadata["dfx:height_units"] == "pixels"
    assert set(np.unique(hf.pixels[..., 1])) == {0.0, 1.0}
    copy = hf.to_numpy()
    copy[0, 0, 0] = 7  # a copy is writable and leaves the image alone
    assert hf.pixels[0, 0, 0] == 0


def test_meshes_numpy_views_and_files(dfx, tmp_path):
    # A tetrahedron from numpy, smoothed in Python and by dfxtool from the same OBJ.
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32) * 0.01
    t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)
    mesh = dfx.Mesh(v, t, name="tet")
    creased = dfx.Mesh(v, t, crease_edges=[[0, 1], [1, 2]], contact_vertices=[0, 1, 2])
    assert np.array_equal(creased.crease_edges, [[0, 1], [1, 2]])
    assert np.array_equal(creased.contact_vertices, [0, 1, 2])
    with pytest.raises(dfx.Error, match="refers to vertex 9"):
        dfx.Mesh(v, [[0, 1, 9]])
    assert mesh.is_watertight() and mesh.volume() > 0
    meshes = dfx.MeshList([mesh])
    assert np.array_equal(meshes[0].vertices, v) and np.array_equal(meshes[0].triangles, t)
    assert meshes[0].vertices.dtype == np.float32 and meshes[0].triangles.dtype == np.int32
    for ext in ("obj", "ply"):
        path = str(tmp_path / ("tet." + ext))
        meshes.write(path)
        back = dfx.read_meshes(path)
        assert len(back) == 1
        # The same triangles by their corner positions (the reader numbers the
        # vertices in the order the faces first use them).
        assert np.array_equal(back[0].vertices[back[0].triangles], v[t])
    # dfxtool below reads tet.obj with the same reader: smooth what it reads.
    meshes = dfx.read_meshes(str(tmp_path / "tet.obj"))
    smoothed = dfx.smooth(meshes, level=1)
    assert smoothed[0].normals.shape == smoothed[0].vertices.shape
    assert len(smoothed[0].triangles) == 4 * len(t)
    smoothed.write(str(tmp_path / "py.obj"))
    run_dfxtool(tmp_path / "tet.obj", "--smooth:level=1", "-o", tmp_path / "dfxtool.obj")
    assert filecmp.cmp(tmp_path / "py.obj", tmp_path / "dfxtool.obj", shallow=False)
    # dfxtool's PLY reads back with its normals.
    run_dfxtool(tmp_path / "tet.obj", "--smooth:level=1", "-o", tmp_path / "dfxtool.ply")
    ply = dfx.read_meshes(str(tmp_path / "dfxtool.ply"))
    assert len(ply[0].triangles) == len(smoothed[0].triangles)
    corners, smoothed_corners = ply[0].triangles, smoothed[0].triangles
    assert np.allclose(ply[0].vertices[corners], smoothed[0].vertices[smoothed_corners],
                       rtol=0, atol=1e-8)
    assert np.allclose(ply[0].normals[corners], smoothed[0].normals[smoothed_corners],
                       rtol=0, atol=1e-6)
