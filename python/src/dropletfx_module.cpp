// SPDX-License-Identifier: Apache-2.0
// _dropletfx: the C++ half of the `dropletfx` Python module (pybind11).
//
// It holds what must be C++: images and mesh lists as the host's stack items
// (dfx::Item) with numpy views of their memory, the operator registry, the
// colour configuration, and one entry point that runs an operator the way
// dfxtool does (dfx/invoke.h: the same parameter checks, input conversions,
// exception guard and output tags), with the GIL released while it runs.
// Reading and writing go through the same core functions as dfxtool
// (dfx/image_io.h), so files and pixels are the same bit for bit.
//
// The Python half (dropletfx/__init__.py) turns Python values into the text
// parameters the declaration checks, OpenImageIO.ImageBufs and numpy arrays
// into Images, and generates one function per operator with its docstring.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <time.h>

#include <cstring>
#include <optional>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include <OpenColorIO/OpenColorIO.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <Imath/half.h>

#include <dfx/color.h>
#include <dfx/describe.h>
#include <dfx/image_io.h>
#include <dfx/invoke.h>
#include <dfx/mesh.h>
#include <dfx/operator.h>
#include <dfx/registry.h>

#include "dfxtool.h"

namespace py = pybind11;
using OIIO::ImageBuf;
using OIIO::ImageSpec;
using OIIO::TypeDesc;

namespace {

/// Raised as dropletfx.Error: an operator's message, a bad input, a file that
/// cannot be read. Never a crash.
struct Error : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// ---------------------------------------------------------------------------
// Registry and colour configuration (one per process)
// ---------------------------------------------------------------------------

dfx::Registry&
registry()
{
    static dfx::Registry* r = new dfx::Registry; // never destroyed: plugins stay loaded
    return *r;
}

std::vector<std::string> g_load_warnings;

/// One ColorContext per config path, made on first use. The choice follows
/// dfxtool: explicit config > $OCIO (read at each call) > the bundled config.
dfx::ColorContext&
color_context(const std::string& explicit_path)
{
    static std::mutex mutex;
    static std::map<std::string, std::unique_ptr<dfx::ColorContext>> cache;
    const char* env = std::getenv("OCIO");
    const std::string key = !explicit_path.empty() ? explicit_path
        : (env && *env)                            ? std::string(env)
                                                   : dfx::ColorContext::bundled_config_path();
    std::lock_guard<std::mutex> lock(mutex);
    auto it = cache.find(key);
    if (it != cache.end())
        return *it->second;
    std::string why;
    std::unique_ptr<dfx::ColorContext> ctx = dfx::ColorContext::create(explicit_path, &why);
    if (!ctx)
        throw Error(why);
    return *(cache[key] = std::move(ctx));
}

// ---------------------------------------------------------------------------
// Pixel types and metadata
// ---------------------------------------------------------------------------

py::dtype
dtype_of(TypeDesc t)
{
    switch (t.basetype) {
    case TypeDesc::UINT8:
        return py::dtype::of<uint8_t>();
    case TypeDesc::INT8:
        return py::dtype::of<int8_t>();
    case TypeDesc::UINT16:
        return py::dtype::of<uint16_t>();
    case TypeDesc::INT16:
        return py::dtype::of<int16_t>();
    case TypeDesc::UINT32:
        return py::dtype::of<uint32_t>();
    case TypeDesc::INT32:
        return py::dtype::of<int32_t>();
    case TypeDesc::HALF:
        return py::dtype("float16");
    case TypeDesc::DOUBLE:
        return py::dtype::of<double>();
    default:
        return py::dtype::of<float>();
    }
}

/// The OIIO pixel type of a numpy dtype; TypeUnknown for those OIIO lacks.
TypeDesc
type_of(const py::dtype& dt)
{
    const char kind = dt.kind();
    const size_t size = size_t(dt.itemsize());
    if (kind == 'f')
        return size == 2 ? OIIO::TypeHalf
            : size == 4  ? OIIO::TypeFloat
            : size == 8  ? TypeDesc(TypeDesc::DOUBLE)
                         : OIIO::TypeUnknown;
    if (kind == 'u')
        return size == 1 ? OIIO::TypeUInt8
            : size == 2  ? OIIO::TypeUInt16
            : size == 4  ? OIIO::TypeUInt32
                         : OIIO::TypeUnknown;
    if (kind == 'i')
        return size == 1 ? TypeDesc(TypeDesc::INT8)
            : size == 2  ? OIIO::TypeInt16
            : size == 4  ? OIIO::TypeInt32
                         : OIIO::TypeUnknown;
    return OIIO::TypeUnknown;
}

/// An attribute's value as Python: a number or string for one value, a tuple
/// for several (the OpenImageIO Python binding's convention).
py::object
attribute_value(const OIIO::ParamValue& p)
{
    const TypeDesc t = p.type();
    const size_t n = size_t(p.nvalues()) * t.basevalues();
    auto element = [&](size_t i) -> py::object {
        switch (t.basetype) {
        case TypeDesc::STRING:
            return py::str(static_cast<const OIIO::ustring*>(p.data())[i].string());
        case TypeDesc::FLOAT:
            return py::float_(static_cast<const float*>(p.data())[i]);
        case TypeDesc::DOUBLE:
            return py::float_(static_cast<const double*>(p.data())[i]);
        case TypeDesc::HALF:
            return py::float_(float(static_cast<const Imath::half*>(p.data())[i]));
        case TypeDesc::INT32:
            return py::int_(static_cast<const int32_t*>(p.data())[i]);
        case TypeDesc::UINT32:
            return py::int_(static_cast<const uint32_t*>(p.data())[i]);
        case TypeDesc::INT16:
            return py::int_(static_cast<const int16_t*>(p.data())[i]);
        case TypeDesc::UINT16:
            return py::int_(static_cast<const uint16_t*>(p.data())[i]);
        case TypeDesc::INT8:
            return py::int_(static_cast<const int8_t*>(p.data())[i]);
        case TypeDesc::UINT8:
            return py::int_(static_cast<const uint8_t*>(p.data())[i]);
        case TypeDesc::INT64:
            return py::int_(static_cast<const int64_t*>(p.data())[i]);
        case TypeDesc::UINT64:
            return py::int_(static_cast<const uint64_t*>(p.data())[i]);
        default:
            return py::none();
        }
    };
    if (n == 1)
        return element(0);
    py::tuple values(n);
    for (size_t i = 0; i < n; ++i)
        values[i] = element(i);
    return std::move(values);
}

/// Every attribute of `spec` as (name, type, value), the type as OIIO spells
/// it ("float[27]", "string", "int"), so OpenImageIO.ImageSpec.attribute(name,
/// TypeDesc(type), value) restores it exactly.
py::list
attribute_list(const ImageSpec& spec)
{
    py::list out;
    for (const OIIO::ParamValue& p : spec.extra_attribs) {
        py::object value = attribute_value(p);
        if (value.is_none())
            continue; // a type without a Python form (pointers)
        out.append(py::make_tuple(p.name().string(), std::string(p.type().c_str()), value));
    }
    return out;
}

/// Set one attribute from Python: `type` as OIIO spells it, or "" to take it
/// from the value (int, float, str, or a sequence of one of them).
void
set_attribute(ImageSpec& spec, const std::string& name, std::string type, const py::handle& value)
{
    std::vector<py::handle> items;
    const bool sequence = py::isinstance<py::tuple>(value) || py::isinstance<py::list>(value);
    if (sequence)
        for (py::handle h : value)
            items.push_back(h);
    else
        items.push_back(value);
    if (items.empty())
        return;
    if (type.empty()) {
        const py::handle first = items[0];
        const char* base = py::isinstance<py::str>(first) ? "string"
            : py::isinstance<py::bool_>(first)            ? "int"
            : py::isinstance<py::int_>(first)             ? "int"
                                                          : "float";
        type = sequence ? std::string(base) + "[" + std::to_string(items.size()) + "]" : base;
    }
    TypeDesc t(type);
    if (t == OIIO::TypeUnknown)
        throw Error("attribute '" + name + "': unknown type '" + type + "'");
    const size_t n = t.basevalues(); // elements x aggregate
    if (n != items.size())
        throw Error("attribute '" + name + "' of type " + type + " needs " + std::to_string(n)
            + " values, got " + std::to_string(items.size()));
    try {
        switch (t.basetype) {
        case TypeDesc::STRING: {
            std::vector<OIIO::ustring> v;
            for (auto h : items)
                v.emplace_back(h.cast<std::string>());
            spec.attribute(name, t, v.data());
            break;
        }
        case TypeDesc::FLOAT: {
            std::vector<float> v;
            for (auto h : items)
                v.push_back(h.cast<float>());
            spec.attribute(name, t, v.data());
            break;
        }
        case TypeDesc::DOUBLE: {
            std::vector<double> v;
            for (auto h : items)
                v.push_back(h.cast<double>());
            spec.attribute(name, t, v.data());
            break;
        }
        case TypeDesc::HALF: {
            std::vector<Imath::half> v;
            for (auto h : items)
                v.push_back(Imath::half(h.cast<float>()));
            spec.attribute(name, t, v.data());
            break;
        }
        default: { // integers, each stored in its own width
            std::vector<char> bytes(t.size());
            for (size_t i = 0; i < items.size(); ++i) {
                const int64_t v = items[i].cast<int64_t>();
                void* slot = bytes.data() + i * t.basesize();
                switch (t.basetype) {
                case TypeDesc::UINT8:
                    *static_cast<uint8_t*>(slot) = uint8_t(v);
                    break;
                case TypeDesc::INT8:
                    *static_cast<int8_t*>(slot) = int8_t(v);
                    break;
                case TypeDesc::UINT16:
                    *static_cast<uint16_t*>(slot) = uint16_t(v);
                    break;
                case TypeDesc::INT16:
                    *static_cast<int16_t*>(slot) = int16_t(v);
                    break;
                case TypeDesc::UINT32:
                    *static_cast<uint32_t*>(slot) = uint32_t(v);
                    break;
                case TypeDesc::INT32:
                    *static_cast<int32_t*>(slot) = int32_t(v);
                    break;
                case TypeDesc::UINT64:
                    *static_cast<uint64_t*>(slot) = uint64_t(v);
                    break;
                case TypeDesc::INT64:
                    *static_cast<int64_t*>(slot) = v;
                    break;
                default:
                    throw Error("attribute '" + name + "': cannot store a value of type " + type);
                }
            }
            spec.attribute(name, t, bytes.data());
            break;
        }
        }
    } catch (const py::cast_error&) {
        throw Error("attribute '" + name + "': the value does not fit the type " + type);
    }
}

// ---------------------------------------------------------------------------
// Image: an image stack item with numpy views
// ---------------------------------------------------------------------------

/// An image as the dfxtool stack holds it: pixels shared (an operator that
/// changes nothing hands back the same image), a colour space or data.
struct Image {
    dfx::Item item;

    const ImageBuf& buf() const { return *item.image; }
};

/// Pixels in memory as one block (H, W, C); a read-only numpy view that keeps
/// the image alive.
py::array
pixel_view(const std::shared_ptr<ImageBuf>& buf)
{
    const ImageSpec& spec = buf->spec();
    if (!buf->localpixels()) {
        // Not in memory (file-backed through the image cache): make it local.
        buf->read(0, 0, /*force=*/true);
    }
    const size_t size = spec.format.size();
    const std::vector<py::ssize_t> shape { spec.height, spec.width, spec.nchannels };
    const std::vector<py::ssize_t> strides { py::ssize_t(buf->scanline_stride()),
        py::ssize_t(buf->pixel_stride()), py::ssize_t(size) };
    auto* keep = new std::shared_ptr<ImageBuf>(buf);
    py::capsule owner(keep, [](void* p) { delete static_cast<std::shared_ptr<ImageBuf>*>(p); });
    py::array view(dtype_of(spec.format), shape, strides,
        buf->localpixels() ? buf->localpixels() : nullptr, owner);
    view.attr("flags").attr("writeable") = false;
    return view;
}

Image
image_from_array(py::array pixels, std::optional<std::vector<std::string>> channels,
    std::optional<std::string> colorspace, bool data, py::object attributes,
    std::optional<int> alpha_channel, std::optional<int> z_channel, int x, int y,
    std::optional<std::vector<int>> full_window, const std::string& source)
{
    if (pixels.ndim() == 2)
        pixels = py::array(pixels.attr("reshape")(pixels.shape(0), pixels.shape(1), 1));
    if (pixels.ndim() != 3)
        throw Error("an image must be a (height, width, channels) or (height, width) array, got "
            + std::to_string(pixels.ndim()) + " dimensions");
    TypeDesc format = type_of(pixels.dtype());
    if (format == OIIO::TypeUnknown) {
        pixels = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(pixels);
        format = OIIO::TypeFloat;
    }
    pixels = py::array::ensure(pixels, py::array::c_style);
    const int height = int(pixels.shape(0)), width = int(pixels.shape(1)),
              nchannels = int(pixels.shape(2));
    if (width <= 0 || height <= 0 || nchannels <= 0)
        throw Error("an image needs pixels: the array is " + std::to_string(height) + "x"
            + std::to_string(width) + "x" + std::to_string(nchannels));
    ImageSpec spec(width, height, nchannels, format);
    spec.x = x, spec.y = y;
    spec.full_x = x, spec.full_y = y, spec.full_width = width, spec.full_height = height;
    if (full_window) {
        if (full_window->size() != 4)
            throw Error("full_window is (x, y, width, height)");
        spec.full_x = (*full_window)[0], spec.full_y = (*full_window)[1];
        spec.full_width = (*full_window)[2], spec.full_height = (*full_window)[3];
    }
    if (channels) {
        if (int(channels->size()) != nchannels)
            throw Error("channels names " + std::to_string(channels->size())
                + " channels, the array has " + std::to_string(nchannels));
        spec.channelnames = *channels;
    }
    // Alpha: as given, else the channel named A or Alpha of a colour image
    // (OIIO's convention); data images have none (coverage is not an alpha).
    spec.alpha_channel = -1;
    spec.z_channel = -1;
    if (alpha_channel)
        spec.alpha_channel = *alpha_channel;
    else if (!data)
        for (int c = 0; c < nchannels; ++c)
            if (spec.channelnames[size_t(c)] == "A" || spec.channelnames[size_t(c)] == "Alpha") {
                spec.alpha_channel = c;
                break;
            }
    if (z_channel)
        spec.z_channel = *z_channel;
    if (spec.alpha_channel >= nchannels || spec.z_channel >= nchannels)
        throw Error("alpha_channel / z_channel is not a channel of the image");
    if (!attributes.is_none()) {
        if (py::isinstance<py::dict>(attributes)) {
            for (auto kv : attributes.cast<py::dict>())
                set_attribute(spec, kv.first.cast<std::string>(), "", kv.second);
        } else {
            for (py::handle entry : attributes) {
                py::tuple t = entry.cast<py::tuple>();
                if (t.size() != 3)
                    throw Error("attributes are (name, type, value) triples or a dict");
                set_attribute(spec, t[0].cast<std::string>(), t[1].cast<std::string>(), t[2]);
            }
        }
    }
    auto buf = std::make_shared<ImageBuf>(spec);
    std::memcpy(buf->localpixels(), pixels.data(), spec.image_bytes());
    Image image;
    image.item.image = buf;
    image.item.is_data = data;
    image.item.source = source;
    if (!data)
        image.item.colorspace
            = colorspace ? *colorspace : dfx::colorspace_from_metadata(spec, format);
    return image;
}

/// The item an operator or a write gets: its colour-space name resolved in
/// `color` (a name, alias or role), as read_item does for files.
dfx::Item
resolved_item(const dfx::Item& item, const dfx::ColorContext& color)
{
    if (item.is_mesh() || item.is_data || item.colorspace.empty())
        return item;
    dfx::Item out = item;
    out.colorspace = color.resolve(item.colorspace);
    if (out.colorspace.empty())
        throw Error("'" + item.source + "': unknown colour space '" + item.colorspace
            + "' (known: " + OIIO::Strutil::join(color.colorspace_names(), ", ") + ")");
    return out;
}

// ---------------------------------------------------------------------------
// Mesh and MeshList
// ---------------------------------------------------------------------------

/// One droplet mesh; shared and read-only once made (numpy views).
struct Mesh {
    std::shared_ptr<const dfx::TriangleMesh> mesh;
};

struct PyMeshList {
    std::shared_ptr<const dfx::MeshList> meshes;
};

template <class T>
py::array
mesh_view(const std::shared_ptr<const dfx::TriangleMesh>& owner, const std::vector<T>& values,
    int columns)
{
    using Scalar = std::conditional_t<std::is_same_v<T, Imath::V3f>, float, int>;
    auto* keep = new std::shared_ptr<const dfx::TriangleMesh>(owner);
    py::capsule capsule(
        keep, [](void* p) { delete static_cast<std::shared_ptr<const dfx::TriangleMesh>*>(p); });
    const std::vector<py::ssize_t> shape { py::ssize_t(values.size()), columns };
    py::array_t<Scalar> view(shape, reinterpret_cast<const Scalar*>(values.data()), capsule);
    view.attr("flags").attr("writeable") = false;
    return std::move(view);
}

py::array
int_view(const std::shared_ptr<const dfx::TriangleMesh>& owner, const std::vector<int>& values)
{
    auto* keep = new std::shared_ptr<const dfx::TriangleMesh>(owner);
    py::capsule capsule(
        keep, [](void* p) { delete static_cast<std::shared_ptr<const dfx::TriangleMesh>*>(p); });
    py::array_t<int> view(py::ssize_t(values.size()), values.data(), capsule);
    view.attr("flags").attr("writeable") = false;
    return std::move(view);
}

template <class V, int N>
std::vector<V>
rows_of(const py::object& array, const char* what)
{
    using Scalar = std::conditional_t<std::is_same_v<V, Imath::V3f>, float, int>;
    std::vector<V> out;
    if (array.is_none())
        return out;
    auto a = py::array_t<Scalar, py::array::c_style | py::array::forcecast>::ensure(array);
    if (!a || (a.size() > 0 && (a.ndim() != 2 || a.shape(1) != N)))
        throw Error(std::string(what) + " must be an (n, " + std::to_string(N) + ") array");
    out.resize(size_t(a.size() / N));
    std::memcpy(static_cast<void*>(out.data()), a.data(), out.size() * sizeof(V));
    return out;
}

Mesh
make_mesh(const py::object& vertices, const py::object& triangles, const py::object& normals,
    const std::string& name, const py::object& crease_edges, const py::object& contact_vertices)
{
    auto mesh = std::make_shared<dfx::TriangleMesh>();
    mesh->name = name;
    mesh->positions = rows_of<Imath::V3f, 3>(vertices, "vertices");
    mesh->triangles = rows_of<Imath::V3i, 3>(triangles, "triangles");
    mesh->normals = rows_of<Imath::V3f, 3>(normals, "normals");
    mesh->crease_edges = rows_of<Imath::V2i, 2>(crease_edges, "crease_edges");
    if (!contact_vertices.is_none()) {
        auto a
            = py::array_t<int, py::array::c_style | py::array::forcecast>::ensure(contact_vertices);
        mesh->contact_vertices.assign(a.data(), a.data() + a.size());
    }
    const int nv = int(mesh->positions.size());
    if (!mesh->normals.empty() && int(mesh->normals.size()) != nv)
        throw Error("normals must have one row per vertex (or none)");
    for (const Imath::V3i& t : mesh->triangles)
        for (int k = 0; k < 3; ++k)
            if (t[k] < 0 || t[k] >= nv)
                throw Error("a triangle refers to vertex " + std::to_string(t[k]) + " of "
                    + std::to_string(nv));
    return Mesh { mesh };
}

py::object
item_to_python(dfx::Item item)
{
    if (item.is_mesh())
        return py::cast(PyMeshList { item.meshes });
    if (!item.image)
        return py::none();
    return py::cast(Image { std::move(item) });
}

dfx::Item
item_from_python(const py::handle& value, const std::string& what)
{
    if (py::isinstance<Image>(value))
        return value.cast<const Image&>().item;
    if (py::isinstance<PyMeshList>(value)) {
        dfx::Item item;
        item.meshes = value.cast<const PyMeshList&>().meshes;
        item.source = "MeshList";
        return item;
    }
    throw Error(what + " is a " + py::str(py::type::of(value).attr("__name__")).cast<std::string>()
        + ", not a dropletfx.Image or MeshList");
}

// ---------------------------------------------------------------------------
// Running an operator
// ---------------------------------------------------------------------------

const dfx::Operator&
find_operator(const std::string& name)
{
    std::string key = name;
    while (!key.empty() && key[0] == '-')
        key.erase(0, 1);
    const dfx::Operator* op = registry().find_by_verb(key);
    if (!op)
        op = registry().find_by_name(key);
    if (!op) {
        std::string best;
        int best_distance = 1 << 30;
        for (const dfx::Operator* o : registry().operators()) {
            const int d = dfx::edit_distance(key, o->decl().verb);
            if (d < best_distance)
                best_distance = d, best = o->decl().verb;
        }
        std::string hint;
        if (!best.empty() && best_distance <= std::max<int>(3, int(key.size()) / 2))
            hint = ". Did you mean '" + best + "'?";
        throw Error("no operator named '" + name + "'" + hint);
    }
    return *op;
}

/// A progress callback into Python, shared by the copies the operator makes
/// (copying it takes no GIL); the first exception it raises is kept.
struct ProgressTarget {
    py::function fn;
    std::mutex mutex;
    bool failed = false;
    std::unique_ptr<py::error_already_set> error;
};

struct RunResult {
    py::list outputs;
    std::vector<std::string> warnings, infos;
};

/// The last operator run of the calling thread: when it started and finished
/// on the monotonic clock (CLOCK_MONOTONIC, Python's time.monotonic()), taken
/// inside the region where the GIL is released.
struct LastRun {
    std::string verb;
    double started = 0, finished = 0;
};
thread_local LastRun t_last_run;

/// Release the GIL while operators run (always, except for the test that
/// shows what holding it would do: python/tests/test_gil.py).
bool g_release_gil = true;

double
monotonic_seconds()
{
    timespec ts {};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

RunResult
run(const std::string& name, const py::list& items, bool by_port,
    const std::vector<dfx::ParamText>& given, const std::vector<std::string>& positional,
    int nthreads, std::optional<std::vector<int>> roi, const std::string& config, bool verbose,
    py::object progress)
{
    const dfx::Operator& op = find_operator(name);
    const dfx::OpDecl& decl = op.decl();
    const std::string verb = decl.verb;
    dfx::ColorContext& color = color_context(config);

    // Parameters: every name must be declared (a Python keyword that is not
    // is an error, not dfxtool's warning).
    dfx::Params params(&decl);
    std::vector<std::string> unknown;
    std::string why;
    if (!dfx::make_params(decl, given, positional, params, unknown, &why))
        throw Error(verb + ": " + why);
    if (!unknown.empty())
        throw Error(verb + ": unknown parameter '" + unknown[0]
            + "' (known: " + dfx::known_params_text(decl) + ")");
    for (const std::string& p : decl.positional)
        if (!params.has(p))
            throw Error(verb + ": the parameter '" + p + "' is required");

    // Inputs: by port (None = an absent optional input), or as a stack.
    std::vector<dfx::Item> stack;
    for (size_t k = 0; k < items.size(); ++k)
        if (!items[k].is_none())
            stack.push_back(
                resolved_item(item_from_python(items[k], "input " + std::to_string(k)), color));
    std::vector<dfx::Item> inputs;
    if (by_port) {
        if (items.size() != decl.inputs.size())
            throw Error(verb + ": " + std::to_string(items.size()) + " inputs for "
                + std::to_string(decl.inputs.size()) + " ports");
        size_t next = 0;
        inputs.resize(decl.inputs.size());
        for (size_t k = 0; k < items.size(); ++k)
            if (!items[k].is_none())
                inputs[k] = stack[next++];
    } else {
        size_t depth = 0;
        if (!dfx::take_inputs(decl, stack, inputs, depth, &why, "inputs"))
            throw Error(verb + ": " + why);
        if (depth > 0)
            throw Error(verb + ": " + std::to_string(depth)
                + " more input(s) than it takes (the last inputs are its ports, as on the "
                  "dfxtool stack)");
    }

    dfx::RunOptions options;
    options.color = &color;
    options.nthreads = nthreads;
    options.verbose = verbose;
    if (roi) {
        const std::vector<int>& r = *roi;
        if (r.size() != 4 && r.size() != 6 && r.size() != 8)
            throw Error(
                verb + ": roi is (xbegin, xend, ybegin, yend[, zbegin, zend[, chbegin, chend]])");
        options.roi = OIIO::ROI(r[0], r[1], r[2], r[3], r.size() > 4 ? r[4] : 0,
            r.size() > 4 ? r[5] : 1, r.size() > 6 ? r[6] : 0, r.size() > 6 ? r[7] : 10000);
    }
    std::shared_ptr<ProgressTarget> target;
    if (!progress.is_none()) {
        target = std::make_shared<ProgressTarget>();
        target->fn = progress.cast<py::function>();
        options.progress = [target](double fraction) {
            std::lock_guard<std::mutex> lock(target->mutex);
            if (target->failed)
                return;
            py::gil_scoped_acquire gil;
            try {
                target->fn(fraction);
            } catch (py::error_already_set& e) {
                target->failed = true;
                target->error = std::make_unique<py::error_already_set>(std::move(e));
            }
        };
    }

    std::vector<dfx::Item> outputs;
    dfx::RunReport report;
    bool ok = false;
    LastRun timing;
    timing.verb = verb;
    {
        std::optional<py::gil_scoped_release> release; // other Python threads run meanwhile
        if (g_release_gil)
            release.emplace();
        timing.started = monotonic_seconds();
        ok = dfx::run_operator(op, std::move(inputs), params, options, outputs, report);
        timing.finished = monotonic_seconds();
        options.progress = nullptr;
    }
    t_last_run = timing;
    if (target && target->error)
        throw *target->error;
    if (!ok)
        throw Error(verb + ": " + report.error);
    // The files it asked for (passes=): written as dfx.write writes (float EXR, zip).
    for (const dfx::SideOutput& side : report.side_outputs) {
        dfx::WriteResult written;
        {
            py::gil_scoped_release release;
            written = dfx::write_item(side.item, side.path, color, dfx::WriteOptions());
        }
        if (!written.ok)
            throw Error(verb + ": " + side.param + "=" + side.path + ": " + written.error);
    }
    RunResult result;
    for (dfx::Item& out : outputs)
        result.outputs.append(item_to_python(std::move(out)));
    result.warnings = report.warnings;
    result.infos = report.infos;
    return result;
}

py::dict
declaration(const std::string& name)
{
    const dfx::Operator& op = find_operator(name);
    const dfx::OpDecl& d = op.decl();
    auto ports = [](const std::vector<dfx::PortDesc>& list) {
        py::list out;
        for (const dfx::PortDesc& p : list) {
            py::dict port;
            port["name"] = p.name;
            port["kind"] = dfx::port_kind_name(p.kind);
            port["help"] = p.help;
            port["optional"] = p.optional;
            out.append(port);
        }
        return out;
    };
    py::list params;
    for (const dfx::ParamDesc& p : d.params) {
        py::dict param;
        param["name"] = p.name;
        const char* kinds[] = { "int", "float", "bool", "string", "float_list", "enum" };
        param["kind"] = kinds[int(p.type)];
        param["type"] = dfx::param_type_name(p);
        param["default"] = p.default_value;
        param["help"] = p.help;
        param["min"] = p.min_value;
        param["max"] = p.max_value;
        param["range"] = dfx::param_range_text(p);
        param["choices"] = p.choices;
        param["list_size"] = p.list_size;
        params.append(param);
    }
    py::dict out;
    out["name"] = d.name;
    out["verb"] = d.verb;
    out["help"] = d.help;
    out["description"] = d.description;
    out["origin"] = registry().origin(&op);
    out["positional"] = d.positional;
    out["inputs"] = ports(d.inputs);
    out["outputs"] = ports(d.outputs);
    out["params"] = params;
    out["supports_roi"] = d.supports_roi;
    return out;
}

// ---------------------------------------------------------------------------
// Files
// ---------------------------------------------------------------------------

py::object
read_file(const std::string& path, const std::string& colorspace, const std::string& config,
    const std::string& frame_name)
{
    dfx::ColorContext& color = color_context(config);
    dfx::MeshFrame frame = dfx::MeshFrame::YUp;
    if (!frame_name.empty() && !dfx::parse_mesh_frame(frame_name, frame))
        throw Error("frame='" + frame_name + "' is not 'yup' or 'zup'");
    if (!frame_name.empty() && !dfx::is_mesh_import_file(path))
        throw Error("frame= applies to mesh files (.obj .ply .gltf .glb), not '" + path + "'");
    dfx::Item item;
    std::string why;
    bool ok = false;
    {
        py::gil_scoped_release release;
        ok = dfx::read_item(path, color, colorspace, item, &why, frame);
    }
    if (!ok)
        throw Error(why);
    return item_to_python(std::move(item));
}

void
write_file(const py::object& value, const std::string& path, const std::string& datatype,
    const std::string& compression, const std::string& display, const std::string& view,
    bool no_clobber, const std::string& config)
{
    dfx::ColorContext& color = color_context(config);
    const dfx::Item item = resolved_item(item_from_python(value, "the item to write"), color);
    dfx::WriteOptions options;
    options.datatype = datatype;
    options.compression = compression;
    options.display = display;
    options.view = view;
    options.no_clobber = no_clobber;
    dfx::WriteResult result;
    {
        py::gil_scoped_release release;
        result = dfx::write_item(item, path, color, options);
    }
    if (!result.ok)
        throw Error(result.error);
    if (!result.warning.empty())
        PyErr_WarnEx(PyExc_UserWarning, result.warning.c_str(), 2);
}

Image
convert_colorspace(
    const Image& image, const std::string& to, const std::string& config, int nthreads)
{
    dfx::ColorContext& color = color_context(config);
    const dfx::Item item = resolved_item(image.item, color);
    if (item.is_data)
        throw Error("'" + item.source + "' is data, not a colour image");
    const std::string target = color.resolve(to);
    if (target.empty())
        throw Error("unknown colour space '" + to
            + "' (known: " + OIIO::Strutil::join(color.colorspace_names(), ", ") + ")");
    auto converted = std::make_shared<ImageBuf>();
    std::string why;
    bool ok = false;
    {
        py::gil_scoped_release release;
        ok = color.convert(*converted, *item.image, item.colorspace, target, &why, nthreads);
    }
    if (!ok)
        throw Error(why);
    Image out;
    out.item = item;
    out.item.image = converted;
    out.item.colorspace = target;
    return out;
}

} // namespace

// One block on purpose: a binding table, one entry per class and function, read in order.
PYBIND11_MODULE(_dropletfx, m)
{
    m.doc() = "DropletFX operators (C++ half; use the dropletfx package).";
    // Every Error thrown below reaches Python as dropletfx.Error (a RuntimeError).
    py::register_exception<Error>(m, "Error", PyExc_RuntimeError);

    py::class_<Image>(m, "Image", R"(An image: pixels with channel names, a colour space or data.

Image(pixels, channels=None, colorspace=None, data=False, metadata=None,
      alpha_channel=None, z_channel=None, x=0, y=0, full_window=None)

pixels       numpy array (height, width, channels) or (height, width); uint8,
             uint16, float16, float32 and float64 keep their type, others
             become float32. The pixels are copied.
channels     channel names (default OIIO's: R, G, B, A, ...)
colorspace   the colour space of a colour image (a name, alias or role of the
             config); default from metadata (colorInteropID, dfx:ColorSpace,
             oiio:ColorSpace), else scene_linear for float pixels and sRGB for
             integer ones, as for files.
data         a data image (masks, normals, PROXY, SOLVE): never colour-converted
metadata     dict {name: value} or [(name, type, value)] (type as OIIO spells
             it, e.g. "float[3]") of attributes
An Image is immutable: `pixels` is a read-only view (to_numpy() copies).)")
        .def(py::init(
                 [](py::array pixels, std::optional<std::vector<std::string>> channels,
                     std::optional<std::string> colorspace, bool data, py::object metadata,
                     std::optional<int> alpha_channel, std::optional<int> z_channel, int x, int y,
                     std::optional<std::vector<int>> full_window, const std::string& source) {
                     return image_from_array(pixels, channels, colorspace, data, metadata,
                         alpha_channel, z_channel, x, y, full_window, source);
                 }),
            py::arg("pixels"), py::arg("channels") = py::none(), py::arg("colorspace") = py::none(),
            py::arg("data") = false, py::arg("metadata") = py::none(),
            py::arg("alpha_channel") = py::none(), py::arg("z_channel") = py::none(),
            py::arg("x") = 0, py::arg("y") = 0, py::arg("full_window") = py::none(),
            py::arg("source") = "numpy")
        .def_property_readonly(
            "pixels", [](const Image& i) { return pixel_view(i.item.image); },
            "read-only numpy view (height, width, channels) of the pixels")
        .def(
            "to_numpy", [](const Image& i) { return pixel_view(i.item.image).attr("copy")(); },
            "a writable copy of the pixels (height, width, channels)")
        .def_property_readonly("channels",
            [](const Image& i) { return py::tuple(py::cast(i.buf().spec().channelnames)); })
        .def_property_readonly(
            "colorspace",
            [](const Image& i) -> py::object {
                if (i.item.is_data)
                    return py::none();
                return py::str(i.item.colorspace);
            },
            "the colour space name, None for a data image")
        .def_property_readonly("is_data", [](const Image& i) { return i.item.is_data; })
        .def_property_readonly("width", [](const Image& i) { return i.buf().spec().width; })
        .def_property_readonly("height", [](const Image& i) { return i.buf().spec().height; })
        .def_property_readonly("nchannels", [](const Image& i) { return i.buf().spec().nchannels; })
        .def_property_readonly("x", [](const Image& i) { return i.buf().spec().x; })
        .def_property_readonly("y", [](const Image& i) { return i.buf().spec().y; })
        .def_property_readonly("full_window",
            [](const Image& i) {
                const ImageSpec& s = i.buf().spec();
                return py::make_tuple(s.full_x, s.full_y, s.full_width, s.full_height);
            })
        .def_property_readonly(
            "alpha_channel", [](const Image& i) { return i.buf().spec().alpha_channel; })
        .def_property_readonly("z_channel", [](const Image& i) { return i.buf().spec().z_channel; })
        .def_property_readonly(
            "format", [](const Image& i) { return std::string(i.buf().spec().format.c_str()); },
            "pixel type as OIIO spells it: uint8, half, float, ...")
        .def_property_readonly("source", [](const Image& i) { return i.item.source; })
        .def_property_readonly(
            "metadata",
            [](const Image& i) {
                py::dict d;
                for (py::handle t : attribute_list(i.buf().spec())) {
                    py::tuple entry = t.cast<py::tuple>();
                    d[entry[0]] = entry[2];
                }
                return d;
            },
            "the attributes as a dict {name: value}")
        .def(
            "attributes",
            [](const Image& i, bool tagged, const std::string& config) {
                if (!tagged)
                    return attribute_list(i.buf().spec());
                dfx::ColorContext& color = color_context(config);
                ImageSpec spec = i.buf().spec();
                dfx::tag_colorspace(spec, resolved_item(i.item, color), color);
                return attribute_list(spec);
            },
            py::arg("tagged") = false, py::arg("config") = "",
            R"(The attributes as [(name, type, value)]; tagged=True adds the colour
tags a file would carry (oiio:ColorSpace, colorInteropID, dfx:ColorSpace,
chromaticities; "data"/"raw" for data images).)")
        .def("__repr__", [](const Image& i) {
            const ImageSpec& s = i.buf().spec();
            return "<dropletfx.Image " + std::to_string(s.width) + "x" + std::to_string(s.height)
                + " " + OIIO::Strutil::join(s.channelnames, ",") + " " + s.format.c_str() + " "
                + (i.item.is_data ? std::string("data") : i.item.colorspace) + ">";
        });

    py::class_<Mesh>(
        m, "Mesh", R"(One triangle mesh (world metres, +Y up, counter-clockwise seen from outside).

Mesh(vertices, triangles, normals=None, name="", crease_edges=None, contact_vertices=None)
vertices (n, 3) float32, triangles (m, 3) int32, normals (n, 3) or None,
crease_edges (k, 2) vertex pairs kept sharp by smoothing (the contact line),
contact_vertices: indices on the surface the droplet touches. Copied on
construction; the properties are read-only numpy views.)")
        .def(py::init(&make_mesh), py::arg("vertices"), py::arg("triangles"),
            py::arg("normals") = py::none(), py::arg("name") = "",
            py::arg("crease_edges") = py::none(), py::arg("contact_vertices") = py::none())
        .def_property_readonly("name", [](const Mesh& m) { return m.mesh->name; })
        .def_property_readonly(
            "vertices", [](const Mesh& m) { return mesh_view(m.mesh, m.mesh->positions, 3); })
        .def_property_readonly(
            "triangles", [](const Mesh& m) { return mesh_view(m.mesh, m.mesh->triangles, 3); })
        .def_property_readonly(
            "normals", [](const Mesh& m) { return mesh_view(m.mesh, m.mesh->normals, 3); })
        .def_property_readonly("crease_edges",
            [](const Mesh& m) { return mesh_view(m.mesh, m.mesh->crease_edges, 2); })
        .def_property_readonly("contact_vertices",
            [](const Mesh& m) { return int_view(m.mesh, m.mesh->contact_vertices); })
        .def("is_watertight", [](const Mesh& m) { return dfx::is_watertight(*m.mesh); })
        .def(
            "volume", [](const Mesh& m) { return dfx::signed_volume(*m.mesh); },
            "signed volume (m^3), positive for outward triangles")
        .def("__repr__", [](const Mesh& m) {
            return "<dropletfx.Mesh '" + m.mesh->name + "' "
                + std::to_string(m.mesh->positions.size()) + " vertices, "
                + std::to_string(m.mesh->triangles.size()) + " triangles>";
        });

    py::class_<PyMeshList>(m, "MeshList", R"(A list of droplet meshes, as the operators pass them.

MeshList(meshes=()) from dropletfx.Mesh objects; len(), indexing and iteration
give Mesh objects that share the list's memory. Read-only once made.)")
        .def(py::init([](const std::vector<Mesh>& meshes) {
            dfx::MeshList list;
            for (const Mesh& m : meshes)
                list.push_back(*m.mesh);
            return PyMeshList { std::make_shared<const dfx::MeshList>(std::move(list)) };
        }),
            py::arg("meshes") = std::vector<Mesh>())
        .def("__len__", [](const PyMeshList& l) { return l.meshes->size(); })
        .def("__getitem__",
            [](const PyMeshList& l, long index) {
                const long n = long(l.meshes->size());
                if (index < 0)
                    index += n;
                if (index < 0 || index >= n)
                    throw py::index_error("mesh index out of range");
                // Aliasing: the Mesh keeps the whole list alive.
                return Mesh { std::shared_ptr<const dfx::TriangleMesh>(
                    l.meshes, &(*l.meshes)[size_t(index)]) };
            })
        .def("__repr__", [](const PyMeshList& l) {
            size_t triangles = 0;
            for (const auto& mesh : *l.meshes)
                triangles += mesh.triangles.size();
            return "<dropletfx.MeshList " + std::to_string(l.meshes->size()) + " meshes, "
                + std::to_string(triangles) + " triangles>";
        });

    py::class_<RunResult>(m, "_RunResult")
        .def_readonly("outputs", &RunResult::outputs)
        .def_readonly("warnings", &RunResult::warnings)
        .def_readonly("infos", &RunResult::infos);

    m.def("_load_plugins", [](const std::string& path) {
        const int n
            = registry().load_plugins(path.empty() ? dfx::Registry::default_search_path() : path);
        return py::make_tuple(n, registry().take_warnings());
    });
    m.def(
        "_last_run",
        [] { return py::make_tuple(t_last_run.verb, t_last_run.started, t_last_run.finished); },
        "(verb, started, finished) of this thread's last operator run, time.monotonic() seconds");
    m.def(
        "_set_release_gil", [](bool release) { g_release_gil = release; },
        "Test hook: False makes operators hold the GIL while they run.");
    m.def("_default_plugin_path", &dfx::Registry::default_search_path);
    m.def("_verbs", [] {
        std::vector<std::string> verbs;
        for (const dfx::Operator* op : registry().operators())
            verbs.push_back(op->decl().verb);
        return verbs;
    });
    m.def("_declaration", &declaration);
    m.def("_run", &run, py::arg("name"), py::arg("items"), py::arg("by_port"), py::arg("params"),
        py::arg("positional"), py::arg("nthreads"), py::arg("roi"), py::arg("config"),
        py::arg("verbose"), py::arg("progress"));
    m.def("_read", &read_file, py::arg("path"), py::arg("colorspace") = "", py::arg("config") = "",
        py::arg("frame") = "");
    m.def("_write", &write_file, py::arg("item"), py::arg("path"), py::arg("datatype") = "",
        py::arg("compression") = "", py::arg("display") = "", py::arg("view") = "",
        py::arg("no_clobber") = false, py::arg("config") = "");
    m.def("_to_colorspace", &convert_colorspace, py::arg("image"), py::arg("colorspace"),
        py::arg("config") = "", py::arg("nthreads") = 0);
    m.def(
        "_retag",
        [](const Image& image, const std::optional<std::string>& colorspace) {
            Image out = image;
            out.item.is_data = !colorspace;
            out.item.colorspace = colorspace ? *colorspace : std::string();
            return out;
        },
        py::arg("image"), py::arg("colorspace"));
    m.def(
        "_colorconfig",
        [](const std::string& config) {
            dfx::ColorContext& color = color_context(config);
            py::dict d;
            d["path"] = color.config_path();
            d["origin"] = color.config_origin();
            d["scene_linear"] = color.scene_linear();
            d["colorspaces"] = color.colorspace_names();
            d["display"] = color.default_display();
            d["view"] = color.default_view(color.default_display());
            return d;
        },
        py::arg("config") = "");
    m.def("_bundled_config_path", &dfx::ColorContext::bundled_config_path);
    m.def("_resolve_colorspace", [](const std::string& name, const std::string& config) {
        return color_context(config).resolve(name);
    });
    m.def(
        "_parse_command",
        [](const std::string& text) {
            const dfx::tool::ParsedArg parsed = dfx::tool::parse_arg(text);
            if (!parsed.is_option)
                throw Error("'" + text + "' is not a command (it starts with - or --)");
            return py::make_tuple(parsed.command, parsed.modifiers);
        },
        "Split a dfxtool command '--verb:name=value:...' into (verb, [(name, value)]).");
    m.attr("version") = DFX_VERSION_STRING;
    m.attr("oiio_version") = OIIO_VERSION_STRING;
    m.attr("ocio_version") = OCIO_VERSION;
}
