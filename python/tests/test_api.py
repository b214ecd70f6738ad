# SPDX-License-Identifier: Apache-2.0
"""The module's surface against dfxtool's: the operator list, each generated
function's signature and docstring against `dfxtool --help-op` (the same
declaration), plugins found on DFX_PLUGIN_PATH, the colour-config precedence,
and `cmake --install` putting the module where python3 finds it."""

import inspect
import os
import re
import subprocess
import sys

import pytest

from conftest import BUILD, SOURCE, run_dfxtool


def dfxtool_ops():
    """(verb, origin) pairs from dfxtool --list-ops."""
    lines = run_dfxtool("--list-ops").stdout.splitlines()
    ops = []
    for first, second in zip(lines[::2], lines[1::2]):
        verb = re.search(r"--(\S+)", first).group(1)
        origin = second.strip()[len("from "):]
        ops.append((verb, origin))
    return ops


def help_op_params(verb):
    """name -> (type, default, rest of the line) from dfxtool --help-op."""
    text = run_dfxtool("--help-op", verb).stdout
    params = {}
    section = text.split("Modifiers (--%s:name=value):" % verb)[1]
    for line in section.splitlines():
        m = re.match(r"    (\S+)\s+(\S+)\s+default (\S+)\s*(.*)$", line)
        if m:
            params[m.group(1)] = (m.group(2), m.group(3), m.group(4))
    return params


def test_list_ops_is_dfxtools(dfx):
    ops = [(o.verb, o.origin) for o in dfx.list_ops()]
    assert sorted(ops) == sorted(dfxtool_ops())
    assert len(ops) >= 10  # the ten operators of the README's table


@pytest.mark.parametrize("verb", [v for v, _ in dfxtool_ops()])
def test_function_from_declaration(dfx, verb):
    function = getattr(dfx, verb)
    declared = help_op_params(verb)
    info = {o.verb: o for o in dfx.list_ops()}[verb]
    sig = inspect.signature(function)
    # Every declared parameter is a keyword of the function, with its default.
    for name, (type_name, default, rest) in declared.items():
        assert name in sig.parameters, name
        p = sig.parameters[name]
        assert p.kind == inspect.Parameter.KEYWORD_ONLY
        if default not in ('""',) and type_name in ("int", "float"):
            assert p.default == pytest.approx(float(default)), name
        # The docstring carries the help line and the range as --help-op prints them.
        help_text = rest.split(" range [")[0]
        assert help_text in function.__doc__, (name, help_text)
        if " range [" in rest:
            assert "range [" + rest.split(" range [")[1] in function.__doc__
    # Inputs are the leading positional parameters, in stack order.
    ports = [p["name"] for p in info.inputs]
    positional = [n for n, p in sig.parameters.items()
                  if p.kind == inspect.Parameter.POSITIONAL_OR_KEYWORD]
    assert len(positional) == len(ports)
    assert info.help in function.__doc__
    assert dfx.help_op(verb) == function.__doc__


def test_plugin_from_dfx_plugin_path(tmp_path):
    # The loader tests' fixture plugin (tests/core/fixtures/good_plugin.cpp),
    # alone in a folder on DFX_PLUGIN_PATH, becomes dropletfx.testecho.
    plugin = os.path.join(BUILD, "tests", "bad_plugins", "dfx_test_good.so")
    assert os.path.exists(plugin)
    folder = tmp_path / "plugins"
    folder.mkdir()
    os.symlink(plugin, folder / "dfx_test_good.so")
    code = ("import dropletfx, numpy\n"
            "img = dropletfx.Image(numpy.full((2, 3, 3), 0.5, numpy.float32))\n"
            "out = dropletfx.testecho(img, gain=2)\n"
            "print(dropletfx.testecho.__doc__.splitlines()[2])\n"
            "print(out.pixels.shape, [o.origin for o in dropletfx.list_ops() if o.verb == 'testecho'])\n")
    env = dict(os.environ, DFX_PLUGIN_PATH=str(folder))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "TestEcho: Pushes its input back (test fixture)" in out.stdout
    assert "(2, 3, 3)" in out.stdout and str(folder) in out.stdout


def test_colour_config_precedence(dfx, tmp_path):
    bundled = os.path.join(SOURCE, "ocio_configs", "dfx", "config.ocio")
    code = "import dropletfx, json; print(json.dumps(dropletfx.colorconfig(%s)))"
    env = {k: v for k, v in os.environ.items() if k != "OCIO"}
    # No $OCIO: the bundled config (the build tree's copy of ocio_configs/).
    out = subprocess.run([sys.executable, "-c", code % ""], env=env, capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    assert '"origin": "bundled"' in out.stdout
    assert "ocio_configs/dfx/config.ocio" in out.stdout
    # $OCIO set: that config.
    out = subprocess.run([sys.executable, "-c", code % ""], env=dict(env, OCIO=bundled),
                         capture_output=True, text=True)
    assert '"origin": "$OCIO"' in out.stdout, out.stdout + out.stderr
    # An explicit config wins over $OCIO; a missing one is an error naming it.
    assert dfx.colorconfig(bundled)["origin"] == "--colorconfig"
    with pytest.raises(dfx.Error, match="nowhere.ocio"):
        dfx.colorconfig(str(tmp_path / "nowhere.ocio"))
    with pytest.raises(dfx.Error, match="nowhere.ocio"):
        dfx.read(os.path.join(SOURCE, "samples", "photo", "leaf.jpg"),
                 config=str(tmp_path / "nowhere.ocio"))


def test_cmake_install_puts_the_module_where_python_finds_it(tmp_path):
    prefix = tmp_path / "prefix"
    inst = subprocess.run(["cmake", "--install", BUILD, "--prefix", str(prefix)],
                          capture_output=True, text=True)
    assert inst.returncode == 0, inst.stderr
    site = prefix / "lib" / ("python%d.%d" % sys.version_info[:2]) / "dist-packages"
    assert (site / "dropletfx" / "__init__.py").exists()
    # A clean environment: no build tree on any path, no DFX_PLUGIN_PATH, no $OCIO.
    env = {"PATH": os.environ["PATH"], "PYTHONPATH": str(site)}
    code = ("import dropletfx\n"
            "print(dropletfx.__file__)\n"
            "print(sorted({o.origin.rsplit('/', 1)[0] for o in dropletfx.list_ops()}))\n"
            "print(len(dropletfx.list_ops()), dropletfx.colorconfig()['path'])\n")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=str(tmp_path))
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith(str(site))
    assert lines[1] == str([str(prefix / "lib" / "dfx" / "plugins")])
    count, config = lines[2].split(" ", 1)
    assert int(count) == len(dfxtool_ops())
    assert config == str(prefix / "share" / "dfx" / "ocio_configs" / "dfx" / "config.ocio")
