# SPDX-License-Identifier: Apache-2.0
"""The README's main job from Python equals dfxtool's bit for bit.

Oracle: dfxtool. The chain of samples/run_demo.sh runs once in dfxtool with
every intermediate result written (-o after each operator) and once from
Python, operator by operator, writing the same files; every pair must hold the
same pixels, channels and attributes (EXR, PNG) or the same bytes (OBJ).
samples/run_demo.py, run as a script, must write the same final.exr and
final.png as `bash samples/run_demo.sh`."""

import filecmp
import os
import re
import subprocess
import sys
import warnings

import pytest

from conftest import DFXTOOL, SAMPLES, SOURCE, assert_same_bits, assert_same_image_files, run_dfxtool

LADYBIRD = os.path.join(SAMPLES, "ladybird")
PHOTO = os.path.join(LADYBIRD, "ladybird.jpg")
MATERIALS = os.path.join(LADYBIRD, "ladybird_materials.png")
DROPLETS = os.path.join(LADYBIRD, "ladybird_droplets.png")
HANGING = os.path.join(LADYBIRD, "ladybird_hanging.json")
with open(os.path.join(LADYBIRD, "ladybird_proxy.txt")) as _f:
    PROXY_COMMAND = _f.read().strip()
with open(os.path.join(LADYBIRD, "ladybird_blade_proxy.txt")) as _f:
    BLADE_COMMAND = _f.read().strip()
BLADE_MASK = os.path.join(LADYBIRD, "ladybird_blade_mask.png")
with open(os.path.join(LADYBIRD, "ladybird_sun.txt")) as _f:
    SUN = _f.read().strip()

IMAGES = ["stem.exr", "stemlens.exr", "blade.exr", "proxy.exr", "solve.exr", "surroundings.exr", "env.exr", "heightfield.exr", "I.exr",
          "I_aug.exr", "I_naug.exr", "M.exr", "composite.exr", "final.exr", "final.png"]
MESHES = ["resting.obj", "hanging.obj", "smooth.obj"]


@pytest.fixture(scope="module")
def dfxtool_dir(tmp_path_factory):
    """samples/run_demo.sh's chain in dfxtool, every step written."""
    d = tmp_path_factory.mktemp("dfxtool")
    o = lambda name: str(d / name)  # noqa: E731
    result = run_dfxtool(
        "--threads", "2",
        PHOTO, "--label", "photo",
        PROXY_COMMAND, "--label", "stem", "-o", o("stem.exr"),
        "photo", "stem", "--dofestimate", "--label", "stemlens", "-o", o("stemlens.exr"),
        "photo", BLADE_COMMAND, BLADE_MASK, "--proxymask", "--label", "blade", "-o", o("blade.exr"),
        "stemlens", "blade", "--proxymerge", "--label", "proxy", "-o", o("proxy.exr"),
        "photo", "proxy", MATERIALS, "--strokesolve:" + SUN + ":max_iterations=400", "--label", "solve",
        "-o", o("solve.exr"),
        "photo", "proxy", "--photoenv", "--label", "surroundings", "-o", o("surroundings.exr"),
        "proxy", "solve", "surroundings", "--shrescale:mu=luminance", "--label", "env", "-o", o("env.exr"),
        "proxy", DROPLETS, "--heightfield", "-o", o("heightfield.exr"),
        "--resting", "-o", o("resting.obj"),
        "proxy", "--hanging:max_tilt=30", HANGING, "-o", o("hanging.obj"),
        "--smooth:level=2", "--label", "drops", "-o", o("smooth.obj"),
        "photo", "proxy", "solve", "env", "drops", "--dropletrender",
        "-o", o("M.exr"), "--label", "rM", "--pop",
        "-o", o("I_naug.exr"), "--label", "rN", "--pop",
        "-o", o("I_aug.exr"), "--label", "rA", "--pop",
        "-o", o("I.exr"), "rA", "rN", "rM",
        "--diffcomp", "-o", o("composite.exr"), "photo", "--swap", "rM",
        "--grain", "-o", o("final.exr"), "-o", o("final.png"))
    (d / "stderr.txt").write_text(result.stderr)
    return d


@pytest.fixture(scope="module")
def python_run(tmp_path_factory, dfx):
    """The same chain from Python (generated functions and dropletfx.op)."""
    d = tmp_path_factory.mktemp("python")
    n = 2
    r = {}
    caught = warnings.catch_warnings(record=True)
    r["warnings"] = caught.__enter__()
    warnings.simplefilter("always")
    r["photo"] = photo = dfx.read(PHOTO)
    verb, modifiers = dfx.parse_command(PROXY_COMMAND)
    r["stem"] = stem = dfx.op(verb, [photo], nthreads=n, params=modifiers)
    r["stemlens"] = stemlens = dfx.dofestimate(photo, stem, nthreads=n)
    verb, modifiers = dfx.parse_command(BLADE_COMMAND)
    plane = dfx.op(verb, [photo], nthreads=n, params=modifiers)
    r["blade"] = blade = dfx.proxymask(plane, BLADE_MASK, nthreads=n)
    r["proxy"] = proxy = dfx.proxymerge(stemlens, blade, nthreads=n)
    _, sun = dfx.parse_command("--strokesolve:" + SUN + ":max_iterations=400")
    r["solve"] = solve = dfx.op("strokesolve", [photo, proxy, MATERIALS], nthreads=n,
                                params=sun)
    r["surroundings"] = surroundings = dfx.photoenv(photo, proxy, nthreads=n)
    r["env"] = env = dfx.shrescale(proxy, solve, surroundings, mu="luminance", nthreads=n)
    r["heightfield"] = heights = dfx.heightfield(DROPLETS, nthreads=n)
    r["resting"] = resting = dfx.resting(proxy, heights, nthreads=n)
    r["hanging"] = hanging = dfx.op("hanging", [resting, proxy], placements=HANGING, max_tilt=30,
                                       nthreads=n)
    r["smooth"] = drops = dfx.smooth(hanging, level=2, nthreads=n)
    render = dfx.dropletrender(photo, proxy, solve, env, drops, nthreads=n)
    r.update(I=render.I, I_aug=render.I_aug, I_naug=render.I_naug, M=render.M)
    r["composite"] = composite = dfx.diffcomp(*render, nthreads=n)
    r["final"] = dfx.grain(photo, composite, render.M, nthreads=n)
    caught.__exit__(None, None, None)
    for name in IMAGES + MESHES:
        dfx.write(r[name.split(".")[0]], str(d / name))
    return d, r


@pytest.mark.parametrize("name", IMAGES)
def test_images_equal_dfxtool(dfxtool_dir, python_run, name):
    d, _ = python_run
    assert_same_image_files(dfxtool_dir / name, d / name)


@pytest.mark.parametrize("name", [n for n in IMAGES if n.endswith(".exr")])
def test_in_memory_results_equal_dfxtool(dfxtool_dir, python_run, name):
    # EXRs are float by default: the file holds the pixels exactly.
    _, r = python_run
    assert_same_bits(r[name.split(".")[0]], dfxtool_dir / name)


@pytest.mark.parametrize("name", MESHES)
def test_meshes_equal_dfxtool(dfxtool_dir, python_run, name):
    d, r = python_run
    assert filecmp.cmp(dfxtool_dir / name, d / name, shallow=False), name
    assert len(r[name.split(".")[0]]) > 0


def test_warnings_are_dfxtools(dfxtool_dir, python_run):
    # dfxtool's "WARNING: --verb : why" lines are Python's "verb: why" warnings, and
    # the main job has none (issue 12: "the main job runs with no warning"; the
    # solve converges and agrees with its colour order, samples/ladybird/README.md).
    # Any warning fails here.
    _, r = python_run
    told = sorted(re.findall(r"dfxtool WARNING: --(\S+) : (.*)",
                             (dfxtool_dir / "stderr.txt").read_text()))
    caught = sorted(tuple(str(w.message).split(": ", 1)) for w in r["warnings"]
                    if issubclass(w.category, dfx_warning()))
    assert caught == [tuple(x) for x in told]
    assert told == [], told


def dfx_warning():
    import dropletfx
    return dropletfx.DropletFXWarning


def test_run_demo_py_writes_what_run_demo_sh_writes(tmp_path):
    env = dict(os.environ, DFX_DEMO_OUT=str(tmp_path / "sh"), DFXTOOL=DFXTOOL)
    sh = subprocess.run(["bash", os.path.join(SAMPLES, "run_demo.sh"), "--threads", "2"],
                        env=env, capture_output=True, text=True)
    assert sh.returncode == 0, sh.stderr
    told = re.findall(r"dfxtool WARNING: --(\S+) : (.*)", sh.stderr)
    assert told == [], sh.stderr
    py = subprocess.run([sys.executable, os.path.join(SAMPLES, "run_demo.py"), "--out",
                         str(tmp_path / "py"), "--threads", "2"], capture_output=True, text=True,
                        cwd=SOURCE)
    assert py.returncode == 0, py.stderr
    for name in ("final.exr", "final.png"):
        assert_same_image_files(tmp_path / "sh" / name, tmp_path / "py" / name)
