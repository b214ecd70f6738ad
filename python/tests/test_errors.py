# SPDX-License-Identifier: Apache-2.0
"""Bad inputs raise dropletfx.Error with the operator's message, never crash.

Oracle: dfxtool. The same bad call is made through dfxtool, whose
`dfxtool ERROR: --verb : <why>` line gives the message Python must carry
(Python prefixes the verb: "verb: <why>")."""

import re

import numpy as np
import pytest

from conftest import run_dfxtool


def dfxtool_error(*args):
    result = run_dfxtool(*args, check=False)
    assert result.returncode == 1, result.stderr
    m = re.search(r"dfxtool ERROR: (.+?) : (.*)", result.stderr)
    assert m, result.stderr
    return m.group(1).lstrip("-"), m.group(2)


@pytest.fixture
def files(tmp_path, dfx):
    small = np.linspace(0, 1, 4 * 4 * 3, dtype=np.float32).reshape(4, 4, 3)
    big = np.zeros((8, 8, 3), np.float32)
    strokes = np.zeros((40, 40, 3), np.float32)
    strokes[5:35, 5:35] = 1
    paths = {"small": tmp_path / "small.exr", "big": tmp_path / "big.exr",
             "strokes": tmp_path / "strokes.exr", "missing": tmp_path / "missing.exr"}
    dfx.write(dfx.Image(small), str(paths["small"]))
    dfx.write(dfx.Image(big), str(paths["big"]))
    dfx.write(dfx.Image(strokes, data=True), str(paths["strokes"]))
    return {k: str(v) for k, v in paths.items()}


def expect_same(dfx, call, *dfxtool_args):
    verb, why = dfxtool_error(*dfxtool_args)
    with pytest.raises(dfx.Error) as e:
        call()
    assert str(e.value) == "%s: %s" % (verb, why) or str(e.value) == why
    assert why in str(e.value)
    return str(e.value)


def test_parameter_out_of_range(dfx, files):
    expect_same(dfx, lambda: dfx.proxy(files["small"], depth=-1),
                files["small"], "--proxy:depth=-1")


def test_parameter_bad_choice(dfx, files):
    message = expect_same(dfx, lambda: dfx.proxy(files["small"], shape="cube"),
                          files["small"], "--proxy:shape=cube")
    assert "cube" in message


def test_mismatched_sizes_name_both_images(dfx, files):
    s, b = files["small"], files["big"]
    message = expect_same(dfx, lambda: dfx.diffcomp(s, b, s, s), s, b, s, s, "--diffcomp")
    assert "small.exr" in message and "big.exr" in message


def test_missing_file(dfx, files):
    expect_same(dfx, lambda: dfx.heightfield(files["missing"]), files["missing"], "--heightfield")
    with pytest.raises(dfx.Error, match="missing.exr.*does not exist"):
        dfx.read(files["missing"])


def test_image_where_a_mesh_list_goes(dfx, files):
    message = expect_same(dfx, lambda: dfx.smooth(dfx.read(files["small"])),
                          files["small"], "--smooth")
    assert "must be a mesh list" in message


def test_operator_refuses_its_input(dfx, files):
    # A component larger than max_area is the operator's own error.
    message = expect_same(dfx, lambda: dfx.heightfield(files["strokes"], max_area=10),
                          files["strokes"], "--heightfield:max_area=10")
    assert "max_area" in message


def test_missing_placements_file(dfx, files, tmp_path):
    proxy = dfx.proxy(files["small"])
    nowhere = str(tmp_path / "nowhere.json")
    dfx.write(proxy, str(tmp_path / "proxy.exr"))
    expect_same(dfx, lambda: dfx.hanging(proxy, placements=nowhere),
                str(tmp_path / "proxy.exr"), "--hanging", nowhere)


def test_python_side_errors(dfx, files):
    with pytest.raises(dfx.Error, match="no operator named 'strokesolv'.*strokesolve"):
        dfx.op("strokesolv", [])
    with pytest.raises(dfx.Error, match="unknown parameter 'sigm' .*sigma"):
        dfx.heightfield(files["strokes"], params={"sigm": 1})
    with pytest.raises(dfx.Error, match="needs 4 inputs"):
        dfx.op("diffcomp", [files["small"]])
    with pytest.raises(dfx.Error, match="'placements' is required"):
        dfx.hanging(dfx.proxy(files["small"]))
    with pytest.raises(dfx.Error, match="ROI"):
        dfx.heightfield(files["strokes"], roi=(0, 4, 0, 4))
    with pytest.raises(dfx.Error, match="dimensions"):
        dfx.heightfield(np.zeros((2, 2, 2, 2), np.float32))
    with pytest.raises(dfx.Error, match="cannot use a dict"):
        dfx.heightfield({})
    with pytest.raises(dfx.Error, match="unknown colour space 'nonsense'"):
        dfx.diffcomp(*[dfx.Image(np.zeros((4, 4, 3), np.float32), colorspace="nonsense")] * 4)
    with pytest.raises(TypeError, match="heightfield"):
        dfx.heightfield()
    assert issubclass(dfx.Error, RuntimeError)


CUBE_OBJ = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
            "f -8 -5 -6 -7\nf -4 -3 -2 -1\nf -8 -7 -3 -4\nf -7 -6 -2 -3\n"
            "f -6 -5 -1 -2\nf -5 -8 -4 -1\n")


def test_bad_mesh_files(dfx, tmp_path):
    # The same reader as dfxtool (Open Asset Import, then check_mesh): what it
    # says names the file.
    (tmp_path / "far.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    with pytest.raises(dfx.Error, match="far.obj': OBJ: vertex index out of range"):
        dfx.read_meshes(str(tmp_path / "far.obj"))
    (tmp_path / "bin.ply").write_text("ply\nformat binary_little_endian 1.0\nend_header\n")
    with pytest.raises(dfx.Error, match="bin.ply'"):
        dfx.read_meshes(str(tmp_path / "bin.ply"))
    # An open surface (one quad) is refused: a droplet must be closed.
    (tmp_path / "quad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4 -3 -2 -1\n")
    with pytest.raises(dfx.Error, match="quad.obj': mesh '.*': not a closed"):
        dfx.read_meshes(str(tmp_path / "quad.obj"))
    # Quads with negative (relative) indices are fanned into two triangles each.
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    cube = dfx.read_meshes(str(tmp_path / "cube.obj"))
    assert len(cube[0].triangles) == 12 and len(cube[0].vertices) == 8
    assert cube[0].is_watertight() and abs(cube[0].volume() - 1.0) < 1e-6
    # frame="zup": (x, y, z) -> (x, z, -y).
    turned = dfx.read_meshes(str(tmp_path / "cube.obj"), frame="zup")
    v, w = cube[0].vertices, turned[0].vertices
    assert (w[:, 0] == v[:, 0]).all() and (w[:, 1] == v[:, 2]).all() and (w[:, 2] == -v[:, 1]).all()
    with pytest.raises(dfx.Error, match="frame='up' is not 'yup' or 'zup'"):
        dfx.read_meshes(str(tmp_path / "cube.obj"), frame="up")
    # Inside out: the faces point inwards.
    (tmp_path / "inverted.obj").write_text(
        "\n".join(l if not l.startswith("f") else "f " + " ".join(reversed(l.split()[1:]))
                  for l in CUBE_OBJ.splitlines()) + "\n")
    with pytest.raises(dfx.Error, match="inverted.obj': mesh '.*': the faces point inwards"):
        dfx.read_meshes(str(tmp_path / "inverted.obj"))
    # dfxtool reads it the same way and says the same about a bad file.
    verb, why = dfxtool_error(tmp_path / "quad.obj", "--smooth")
    assert "quad.obj': mesh" in why and "not a closed" in why
