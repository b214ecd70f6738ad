# SPDX-License-Identifier: Apache-2.0
"""DropletFX from Python: every operator on numpy arrays and OpenImageIO ImageBufs.

Every operator of the registry (the plugins of the build or install, and
those on DFX_PLUGIN_PATH) is a function of this module named by its dfxtool
verb, generated from the operator's declaration (signature, types, defaults,
ranges and help)::

    import dropletfx as dfx
    photo = dfx.read("samples/photo/leaf.jpg")
    proxy = dfx.proxy(photo, shape="cylinder", hfov=11.85, depth=0.5,
                      p0=(200, 1705), p1=(1650, -505), radius=1300)
    solve = dfx.strokesolve(photo, proxy, "samples/photo/leaf_materials.png", sun="auto")

or by name with the inputs in dfxtool's stack order::

    solve = dfx.op("strokesolve", inputs=[photo, proxy, strokes], sun="auto")

Inputs may be dropletfx.Image (pixels + channel names + colour space or data),
OpenImageIO.ImageBuf, numpy arrays (height, width[, channels]), file names
(read as dfxtool reads them), and MeshList / Mesh for mesh ports. Outputs are
Images and MeshLists (``output="imagebuf"`` gives ImageBufs; the default
``output="auto"`` does so when an input was an ImageBuf); several outputs come
as a named tuple of the declared output names.

Colour works as in dfxtool: the config is ``config=`` > $OCIO > the bundled
one; colour inputs are converted to scene-linear on use, data inputs never.
Errors raise dropletfx.Error with the operator's message; warnings are Python
warnings (DropletFXWarning). The GIL is released while an operator runs, so
operators in several Python threads run at the same time. ``nthreads`` and
``roi`` mean what they mean in OpenImageIO (0 = all cores; an ROI only for the
operators that declare it, the others raise).

Results are bit-identical to dfxtool's: both hosts run operators through the
same core steps (dfx/invoke.h) and read and write files with the same code.
"""

import collections
import inspect
import keyword
import os
import sys
import warnings

from . import _dropletfx as _cx

Error = _cx.Error
Image = _cx.Image
Mesh = _cx.Mesh
MeshList = _cx.MeshList

__version__ = _cx.version
__all__ = [
    "Error", "DropletFXWarning", "Image", "Mesh", "MeshList", "OperatorInfo",
    "op", "last_run", "LastRun", "list_ops", "help_op", "load_plugins", "read", "write", "read_meshes",
    "to_colorspace", "retag", "colorconfig", "parse_command",
]


class DropletFXWarning(UserWarning):
    """A warning of an operator or a plugin (dfxtool prints these as WARNING)."""


Error.__doc__ = """An operator's error, a bad input or an unreadable file (the message as dfxtool prints it)."""

# Keyword arguments every operator function takes besides its parameters.
HOST_OPTIONS = ("nthreads", "roi", "config", "output", "verbose", "progress", "params")

OperatorInfo = collections.namedtuple(
    "OperatorInfo",
    "name verb help description origin inputs outputs params positional supports_roi")
OperatorInfo.__doc__ = "An operator's declaration (list_ops()); inputs, outputs and params are dicts."


# ---------------------------------------------------------------------------
# Values: Python -> parameter text, inputs -> Images / MeshLists
# ---------------------------------------------------------------------------

def _scalar_text(value):
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()  # numpy scalar
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back as the same double
    return str(value)


def _param_text(value):
    """A parameter's value as dfxtool would have it typed."""
    if isinstance(value, (str, bytes, os.PathLike)):
        return os.fsdecode(value) if not isinstance(value, str) else value
    if hasattr(value, "__len__") and hasattr(value, "__iter__"):
        return ",".join(_scalar_text(v) for v in value)
    return _scalar_text(value)


def _is_imagebuf(value):
    oiio = sys.modules.get("OpenImageIO")
    return oiio is not None and isinstance(value, oiio.ImageBuf)


def _as_item(value, config):
    """An operator input as the C++ side takes it: Image or MeshList."""
    if isinstance(value, (Image, MeshList)) or value is None:
        return value
    if isinstance(value, Mesh):
        return MeshList([value])
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, Mesh) for v in value):
        return MeshList(list(value))
    if isinstance(value, (str, os.PathLike)):
        return read(value, config=config)
    if _is_imagebuf(value):
        return Image.from_imagebuf(value, config=config)
    if hasattr(value, "__array_interface__") or hasattr(value, "__array__"):
        import numpy
        return Image(numpy.asarray(value))
    raise Error("cannot use a %s as an operator input (an Image, OpenImageIO.ImageBuf, numpy "
                "array, file name, Mesh or MeshList)" % type(value).__name__)


def _roi_tuple(roi):
    if roi is None:
        return None
    if hasattr(roi, "xbegin"):  # OpenImageIO.ROI
        if hasattr(roi, "defined") and not roi.defined:
            return None
        return [roi.xbegin, roi.xend, roi.ybegin, roi.yend, roi.zbegin, roi.zend,
                roi.chbegin, roi.chend]
    return [int(v) for v in roi]


# ---------------------------------------------------------------------------
# OpenImageIO.ImageBuf <-> Image: pixels through numpy, the spec through its
# fields and every attribute with its OIIO type (what the OIIO Python binding
# can express: ints, floats, strings and their arrays).
# ---------------------------------------------------------------------------

def _from_imagebuf(buf, colorspace=None, data=None, config=None):
    """An Image from an OpenImageIO.ImageBuf (pixels in their own type, channel
    names, alpha/z channels, origin, full window, every attribute). The colour
    space is `colorspace`, else the buffer's metadata (colorInteropID,
    dfx:ColorSpace, oiio:ColorSpace), else scene_linear for float pixels and
    sRGB for integer ones; a buffer tagged "data" (as dropletfx writes data
    images) is data. A name the config knows is stored as its canonical name
    (colorInteropID "lin_ap1_scene" -> "acescg"), as dfxtool's reader does."""
    if buf.has_error:
        raise Error("ImageBuf '%s': %s" % (buf.name, buf.geterror()))
    spec = buf.spec()
    if spec.depth > 1:
        raise Error("ImageBuf '%s' is a volume (depth %d); operators take 2-D images"
                    % (buf.name, spec.depth))
    pixels = buf.get_pixels(spec.format)
    if pixels is None or buf.has_error:
        raise Error("ImageBuf '%s' has no pixels: %s" % (buf.name, buf.geterror()))
    attributes = [(p.name, str(p.type), p.value) for p in spec.extra_attribs]
    if data is None:
        tags = {p.name: p.value for p in spec.extra_attribs
                if p.name in ("colorInteropID", "dfx:ColorSpace")}
        data = colorspace is None and "data" in tags.values()
    image = Image(pixels.reshape(spec.height, spec.width, spec.nchannels),
                  channels=list(spec.channelnames), colorspace=colorspace, data=data,
                  metadata=attributes, alpha_channel=spec.alpha_channel,
                  z_channel=spec.z_channel, x=spec.x, y=spec.y,
                  full_window=(spec.full_x, spec.full_y, spec.full_width, spec.full_height),
                  source=buf.name or "ImageBuf")
    if not image.is_data:
        canonical = _cx._resolve_colorspace(image.colorspace, config or "")
        if canonical and canonical != image.colorspace:
            image = _cx._retag(image, canonical)
    return image


def _to_imagebuf(image, config=None):
    """An OpenImageIO.ImageBuf with the Image's pixels (same type), channel
    names, alpha/z channels, origin, full window and attributes, and its colour
    space as a file would carry it (oiio:ColorSpace, colorInteropID,
    dfx:ColorSpace; "data" for data images)."""
    import OpenImageIO as oiio
    spec = oiio.ImageSpec(image.width, image.height, image.nchannels, oiio.TypeDesc(image.format))
    spec.channelnames = tuple(image.channels)
    spec.alpha_channel = image.alpha_channel
    spec.z_channel = image.z_channel
    spec.x, spec.y = image.x, image.y
    spec.full_x, spec.full_y, spec.full_width, spec.full_height = image.full_window
    for name, type_name, value in image.attributes(tagged=True, config=config or ""):
        spec.attribute(name, oiio.TypeDesc(type_name), value)
    buf = oiio.ImageBuf(spec)
    if not buf.set_pixels(oiio.ROI(), image.pixels):
        raise Error("cannot make an ImageBuf: %s" % buf.geterror())
    return buf


def _image_write(self, path, **options):
    """Write the image as dfxtool's -o does (see dropletfx.write)."""
    write(self, path, **options)


def _image_with_colorspace(self, colorspace):
    """The same pixels tagged with another colour space (dfxtool --iscolorspace);
    None makes it data."""
    return retag(self, colorspace)


def _image_to_colorspace(self, colorspace, config=None, nthreads=0):
    """The pixels converted to another colour space (dfxtool --tocolorspace)."""
    return to_colorspace(self, colorspace, config=config, nthreads=nthreads)


Image.from_imagebuf = staticmethod(_from_imagebuf)
Image.to_imagebuf = _to_imagebuf
Image.write = _image_write
Image.with_colorspace = _image_with_colorspace
Image.to_colorspace = _image_to_colorspace
MeshList.write = _image_write
MeshList.__iter__ = lambda self: (self[i] for i in range(len(self)))
MeshList.read = staticmethod(lambda path, frame=None: read_meshes(path, frame))
MeshList.write.__doc__ = "Write the meshes to .obj or .ply (as dfxtool's -o does)."


# ---------------------------------------------------------------------------
# Files and colour
# ---------------------------------------------------------------------------

def read(path, colorspace=None, config=None, output="image", frame=None):
    """Read a file as dfxtool reads it: an image (float pixels tagged with its
    colour space: `colorspace`, else the file's colorInteropID / dfx:ColorSpace /
    oiio:ColorSpace, else scene_linear for float files and sRGB for 8-bit ones)
    or, for .obj / .ply / .gltf / .glb, a checked MeshList (frame="zup" turns a
    Z-up file to +Y up, as dfxtool -i:frame=zup). output="imagebuf" returns an
    OpenImageIO.ImageBuf."""
    item = _cx._read(os.fspath(path), colorspace or "", config or "", frame or "")
    return _convert_output(item, output == "imagebuf", config)


def read_meshes(path, frame=None):
    """Read an .obj, .ply (ASCII or binary), .gltf or .glb file as a MeshList,
    with dfxtool's reader (Open Asset Import; node transforms applied, corners
    welded, every mesh checked closed, outward and finite). frame="zup" turns a
    Z-up file (Blender's axes) to DropletFX's +Y up. Crease edges and contact
    vertices are not stored in these formats."""
    item = read(path, frame=frame)
    if not isinstance(item, MeshList):
        raise Error("'%s' is not a mesh file (.obj, .ply, .gltf or .glb)" % os.fspath(path))
    return item


def write(item, path, datatype=None, compression=None, display=None, view=None,
          no_clobber=False, config=None):
    """Write an Image (or ImageBuf / numpy array) or a MeshList as dfxtool's -o
    does: atomically; EXR float by default with chromaticities and
    colorInteropID; PNG/JPEG through the config's display/view; data as it is;
    meshes to .obj / .ply. datatype: "half", "float", "uint8", "uint16";
    compression: "zip", "piz", "dwaa:45", ..."""
    _cx._write(_as_item(item, config), os.fspath(path), datatype or "", compression or "",
               display or "", view or "", bool(no_clobber), config or "")


def to_colorspace(image, colorspace, config=None, nthreads=0):
    """Convert a colour image to another colour space of the config (dfxtool --tocolorspace)."""
    return _cx._to_colorspace(_as_item(image, config), colorspace, config or "", nthreads)


def retag(image, colorspace):
    """The same pixels with another colour-space tag (dfxtool --iscolorspace);
    colorspace=None makes the image data."""
    return _cx._retag(_as_item(image, None), colorspace)


def colorconfig(config=None):
    """The colour configuration used: dict with path, origin ("--colorconfig"
    for an explicit config, "$OCIO" or "bundled"), scene_linear, colorspaces,
    default display and view."""
    return _cx._colorconfig(config or "")


def parse_command(text):
    """Split a dfxtool command '--verb:name=value:...' (as in
    samples/photo/leaf_proxy.txt) into (verb, {name: value}), with dfxtool's
    own grammar (quotes protect ':')."""
    verb, modifiers = _cx._parse_command(text)
    return verb, dict(modifiers)


# ---------------------------------------------------------------------------
# Running operators
# ---------------------------------------------------------------------------

def _convert_output(item, as_imagebuf, config):
    if as_imagebuf and isinstance(item, Image):
        return _to_imagebuf(item, config)
    return item


def _params_text(decl, values):
    given = []
    for name, value in values.items():
        if value is None:
            continue  # unset: the operator's default or its inputs' metadata
        given.append((name, _param_text(value)))
    return given


def _call(decl, items, by_port, values, nthreads, roi, config, output, verbose, progress,
          stacklevel=3):
    if output not in ("auto", "image", "imagebuf"):
        raise Error("output must be 'auto', 'image' or 'imagebuf', got %r" % (output,))
    as_imagebuf = output == "imagebuf" or (output == "auto" and any(_is_imagebuf(v) for v in items))
    converted = [_as_item(v, config) for v in items]
    result = _cx._run(decl["verb"], converted, by_port, _params_text(decl, values), [],
                      int(nthreads), _roi_tuple(roi), config or "", bool(verbose), progress)
    for message in result.warnings:
        warnings.warn("%s: %s" % (decl["verb"], message), DropletFXWarning, stacklevel=stacklevel)
    if verbose:
        for message in result.infos:
            print("dropletfx %s : %s" % (decl["verb"], message), file=sys.stderr)
    outputs = [_convert_output(o, as_imagebuf, config) for o in result.outputs]
    if len(outputs) == 1:
        return outputs[0]
    names = [_identifier(p["name"]) for p in decl["outputs"]]
    if len(names) == len(outputs) and len(set(names)) == len(names):
        return _result_type(decl["verb"], names)(*outputs)
    return tuple(outputs)


_RESULT_TYPES = {}


def _result_type(verb, names):
    key = (verb, tuple(names))
    if key not in _RESULT_TYPES:
        _RESULT_TYPES[key] = collections.namedtuple(verb + "_result", names)
    return _RESULT_TYPES[key]


def _identifier(name):
    text = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    if not text or text[0].isdigit() or keyword.iskeyword(text):
        text = "_" + text
    return text


def op(name, inputs=(), *, nthreads=0, roi=None, config=None, output="auto", verbose=False,
       progress=None, params=None, **kwargs):
    """Run the operator `name` (its verb, e.g. "strokesolve", or its name,
    "MaterialStrokeSolve") on `inputs` given in dfxtool's stack order: the last
    inputs fill its ports as the top of the stack would, an optional port is
    filled only by an item of its kind (image or mesh list).

    Parameters are keyword arguments (or a dict `params=` for names that are
    not Python identifiers or clash with the options below), checked against
    the declaration exactly as dfxtool checks its modifiers; None leaves one
    unset. Options: nthreads (0 = all cores), roi (OpenImageIO.ROI or
    (xbegin, xend, ybegin, yend[, ...]), only for operators that support it),
    config (OCIO config file; default $OCIO, else the bundled config), output
    ("auto", "image" or "imagebuf"), verbose (print the operator's figures to
    stderr), progress (a function of the fraction done, called from the
    operator's threads).

    Returns the single output, or a named tuple of the declared outputs."""
    decl = _declaration(name)
    values = dict(params or {})
    values.update(kwargs)
    return _call(decl, list(inputs), False, values, nthreads, roi, config, output, verbose,
                 progress)


_DECLARATIONS = {}


def _declaration(name):
    decl = _cx._declaration(name)
    _DECLARATIONS[decl["verb"]] = decl
    return decl


LastRun = collections.namedtuple("LastRun", "verb started finished")
LastRun.__doc__ = ("The calling thread's last operator run: its verb and when it started and "
                   "finished (time.monotonic() seconds), measured while the GIL was released.")


def last_run():
    """The calling thread's last operator run (LastRun: verb, started, finished)."""
    return LastRun(*_cx._last_run())


def list_ops():
    """Every registered operator's declaration (OperatorInfo), sorted by name,
    with the plugin file each comes from (dfxtool --list-ops)."""
    out = []
    for verb in _cx._verbs():
        d = _declaration(verb)
        out.append(OperatorInfo(d["name"], d["verb"], d["help"], d["description"], d["origin"],
                                d["inputs"], d["outputs"], d["params"], d["positional"],
                                d["supports_roi"]))
    return out


def help_op(name):
    """The docstring of one operator's function (its declaration as Python)."""
    return _docstring(_declaration(name), _signature(_declaration(name))[0])


# ---------------------------------------------------------------------------
# One function per operator, from its declaration
# ---------------------------------------------------------------------------

def _python_default(param):
    """The declared default as a Python value (None when unset)."""
    text = param["default"]
    kind = param["kind"]
    if text == "" and kind != "string":
        return None
    try:
        if kind == "int":
            return int(float(text))
        if kind == "float":
            return float(text)
        if kind == "bool":
            return text.strip().lower() in ("1", "true", "on", "yes")
        if kind == "float_list":
            return tuple(float(v) for v in text.split(","))
    except ValueError:
        return text
    return text


_ANNOTATIONS = {"int": int, "float": float, "bool": bool, "string": str, "enum": str}


def _port_parameter_names(decl):
    """Python names for the input ports (a port named like a parameter or an
    option gets the suffix _in)."""
    taken = {p["name"] for p in decl["params"]} | set(HOST_OPTIONS)
    names = []
    for port in decl["inputs"]:
        n = _identifier(port["name"])
        while n in taken or n in names:
            n += "_in"
        names.append(n)
    return names


def _signature(decl):
    port_names = _port_parameter_names(decl)
    P = inspect.Parameter
    parameters = []
    for port, pname in zip(decl["inputs"], port_names):
        if not port["optional"]:
            parameters.append(P(pname, P.POSITIONAL_OR_KEYWORD))
    for port, pname in zip(decl["inputs"], port_names):
        if port["optional"]:
            parameters.append(P(pname, P.POSITIONAL_OR_KEYWORD, default=None))
    param_names = []
    for param in decl["params"]:
        n = param["name"]
        if not n.isidentifier() or keyword.iskeyword(n) or n in HOST_OPTIONS:
            continue  # reachable through params={...}
        annotation = _ANNOTATIONS.get(param["kind"], tuple)
        # dfxtool's positional arguments (hanging's placements) have no default.
        default = None if n in decl["positional"] else _python_default(param)
        parameters.append(P(n, P.KEYWORD_ONLY, default=default, annotation=annotation))
        param_names.append(n)
    parameters += [
        P("nthreads", P.KEYWORD_ONLY, default=0, annotation=int),
        P("roi", P.KEYWORD_ONLY, default=None),
        P("config", P.KEYWORD_ONLY, default=None),
        P("output", P.KEYWORD_ONLY, default="auto", annotation=str),
        P("verbose", P.KEYWORD_ONLY, default=False, annotation=bool),
        P("progress", P.KEYWORD_ONLY, default=None),
        P("params", P.KEYWORD_ONLY, default=None),
    ]
    return inspect.Signature(parameters), port_names, param_names


def _docstring(decl, signature):
    kinds = {"colour": "colour image", "data": "data image", "mesh": "MeshList"}
    lines = ["%s%s" % (decl["verb"], signature), "",
             "%s: %s" % (decl["name"], decl["help"]),
             "(dfxtool --%s; from %s)" % (decl["verb"], decl["origin"]), ""]
    if decl["description"]:
        lines += [decl["description"], ""]
    lines.append("Inputs:")
    for port, pname in zip(decl["inputs"], _port_parameter_names(decl)):
        lines.append("    %s : %s%s" % (pname, kinds[port["kind"]],
                                        ", optional" if port["optional"] else ""))
        lines.append("        " + port["help"])
    lines.append("Returns:" if len(decl["outputs"]) == 1
                 else "Returns a named tuple (%s):" % ", ".join(p["name"] for p in decl["outputs"]))
    for port in decl["outputs"]:
        lines.append("    %s : %s" % (port["name"], kinds[port["kind"]]))
        lines.append("        " + port["help"])
    lines.append("Parameters (keyword only; None or absent = the declared default):")
    if not decl["params"]:
        lines.append("    (none)")
    for param in decl["params"]:
        default = param["default"]
        default_text = "unset" if default == "" else default
        lines.append("    %s : %s, default %s%s" % (param["name"], param["type"], default_text,
                                                   param["range"].replace(" range", ", range")))
        lines.append("        " + param["help"])
    if decl["positional"]:
        lines.append("Required: %s (dfxtool's positional argument%s)."
                     % (", ".join(decl["positional"]), "s" if len(decl["positional"]) > 1 else ""))
    lines += ["Options: nthreads (0 = all cores), roi (%s), config (OCIO config), "
              "output ('auto', 'image', 'imagebuf'), verbose, progress, params (a dict of "
              "parameters); see dropletfx.op." %
              ("supported" if decl["supports_roi"] else "not supported: whole images")]
    return "\n".join(lines)


def _make_function(decl):
    signature, port_names, _ = _signature(decl)
    verb = decl["verb"]

    def operator_function(*args, **kwargs):
        try:
            bound = signature.bind(*args, **kwargs)
        except TypeError as e:
            raise TypeError("%s: %s" % (verb, e)) from None
        arguments = dict(bound.arguments)
        items = [arguments.pop(n, None) for n in port_names]
        options = {k: arguments.pop(k) for k in list(arguments) if k in HOST_OPTIONS}
        values = dict(options.pop("params", None) or {})
        values.update(arguments)
        return _call(decl, items, True, values, options.get("nthreads", 0),
                     options.get("roi"), options.get("config"), options.get("output", "auto"),
                     options.get("verbose", False), options.get("progress"))

    operator_function.__name__ = _identifier(verb)
    operator_function.__qualname__ = operator_function.__name__
    operator_function.__module__ = __name__
    operator_function.__signature__ = signature
    operator_function.__doc__ = _docstring(decl, signature)
    return operator_function


_GENERATED = set()
_RESERVED = set(globals()) | set(__all__)


def _generate_functions():
    module = sys.modules[__name__]
    for name in list(_GENERATED):
        delattr(module, name)
    _GENERATED.clear()
    for verb in _cx._verbs():
        decl = _declaration(verb)
        name = _identifier(verb)
        if name in _RESERVED:
            warnings.warn("operator --%s has no function of its own (the name is taken); "
                          "use dropletfx.op(%r, ...)" % (verb, verb), DropletFXWarning)
            continue
        setattr(module, name, _make_function(decl))
        _GENERATED.add(name)


def load_plugins(path=None):
    """Load the plugins of a ':'-separated folder list (default: $DFX_PLUGIN_PATH,
    then <prefix>/lib/dfx/plugins, as dfxtool) and make a function for each new
    operator. Files that are not plugins give one warning each. Returns the
    number of operators added."""
    count, messages = _cx._load_plugins(path or "")
    for message in messages:
        warnings.warn("plugins: " + message, DropletFXWarning, stacklevel=2)
    _generate_functions()
    return count


load_plugins()
