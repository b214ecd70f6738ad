// SPDX-License-Identifier: Apache-2.0
// The one declaration every operator makes of itself, the values that travel on
// the dfxtool stack, and the interface the host calls.
//
// An operator is declared once (OpDecl): name, CLI verb, help, typed parameters
// with defaults and ranges, and its inputs and outputs with their kind (colour,
// data or mesh). dfxtool builds its parsing, `--help-op` and the warning for an
// unknown modifier from that declaration; the parameters come from the
// operator's ParamTable (dfx/param_table.h), so nothing about an operator is
// written twice (docs/adding-an-operator.md).
#pragma once

#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <OpenImageIO/imagebuf.h>

namespace dfx {

struct TriangleMesh;
using MeshList = std::vector<TriangleMesh>;
class ColorContext;

/// What an input or output port carries.
///  - Colour: scene-linear float RGB(A); the host converts colour inputs on read.
///  - Data:   masks, strokes, normals, height fields; never colour-converted.
///  - Mesh:   droplet geometry (a MeshList), written by `-o x.obj|x.ply`.
enum class PortKind { Colour, Data, Mesh };

struct PortDesc {
    std::string name; ///< e.g. "I", "I_aug", "strokes"
    PortKind kind = PortKind::Colour;
    std::string help;
    bool optional = false; ///< optional inputs are taken only if present on the stack
};

enum class ParamType { Int, Float, Bool, String, FloatList, Enum };

struct ParamDesc {
    std::string name;
    ParamType type = ParamType::Float;
    std::string default_value; ///< as it would be typed on the command line
    std::string help;
    double min_value = -std::numeric_limits<double>::infinity();
    double max_value = std::numeric_limits<double>::infinity();
    std::vector<std::string> choices; ///< for Enum
    int list_size = 0; ///< FloatList: required length (0 = any)
};

/// The declaration of one operator.
struct OpDecl {
    std::string name; ///< registry name, CamelCase: "DifferentialComposite"
    std::string verb; ///< CLI verb without dashes: "diffcomp"
    std::string help; ///< one line
    std::string description; ///< the maths and the stack order, for --help-op
    /// Positional arguments that follow the verb on the command line (e.g. a
    /// placement file). They are stored as parameters of the same name, which
    /// must also appear in `params` (type String).
    std::vector<std::string> positional;
    std::vector<PortDesc> inputs; ///< in stack order: inputs[0] is deepest
    std::vector<PortDesc> outputs; ///< pushed in this order (last = new top)
    std::vector<ParamDesc> params;
    /// run() computes only OpContext::roi when it is defined (the ImageBufAlgo
    /// meaning of ROI). Operators that work on whole images leave this false
    /// and a host refuses a defined ROI for them (dfx/invoke.h).
    bool supports_roi = false;

    const ParamDesc* find_param(const std::string& param_name) const;
    int required_input_count() const;
};

/// One value on the dfxtool stack: an image (colour or data) or a mesh list.
/// Images are shared, so `--dup` and pass-through cost nothing.
struct Item {
    std::shared_ptr<OIIO::ImageBuf> image;
    std::shared_ptr<const MeshList> meshes;
    /// Colour space of `image` as named in the config; empty for data images.
    std::string colorspace;
    bool is_data = false;
    std::string source; ///< file name or producing verb, for messages

    bool is_mesh() const { return meshes != nullptr && image == nullptr; }
    static Item colour(OIIO::ImageBuf buf, std::string colorspace, std::string source = {});
    static Item data(OIIO::ImageBuf buf, std::string source = {});
    static Item mesh(MeshList meshes, std::string source = {});
};

/// The output of a mesh operator that appends to an optional mesh list below
/// its inputs (`below`, empty Item when absent): that list followed by
/// `created`; `below` itself when nothing was created (identity is free).
Item append_meshes(const Item& below, MeshList created, std::string source);

/// Parsed modifier values of one invocation, checked against the declaration.
/// Operators read them through their ParamTable (dfx/param_table.h), which
/// fills a Settings struct; the getters below return the given value or the
/// declared default. Reading a name the declaration lacks (a typo) returns
/// 0 / "" and is recorded: the host then fails the command with an internal
/// error naming it, instead of running on a silent 0.
class Params {
public:
    Params() = default;
    explicit Params(const OpDecl* decl)
        : m_decl(decl)
    {
    }

    /// Set a value given as text; returns false (and a reason) when the name is
    /// not declared or the text is not a valid value of the declared type/range.
    bool set(const std::string& name, const std::string& value, std::string* why = nullptr);
    bool has(const std::string& name) const { return m_values.count(name) != 0; }

    int get_int(const std::string& name) const;
    float get_float(const std::string& name) const;
    bool get_bool(const std::string& name) const;
    std::string get_string(const std::string& name) const;
    std::vector<float> get_floats(const std::string& name) const;

    const std::map<std::string, std::string>& given() const { return m_values; }
    /// Names read by a getter that the declaration does not have.
    const std::vector<std::string>& undeclared_reads() const { return m_undeclared; }

private:
    std::string raw(const std::string& name) const;
    const OpDecl* m_decl = nullptr;
    std::map<std::string, std::string> m_values;
    mutable std::vector<std::string> m_undeclared;
};

/// Validate `text` as a value of `param`. Shared by Params::set and tests.
bool check_param_value(const ParamDesc& param, const std::string& text, std::string* why);

/// A file an operator asks its host to write besides its outputs
/// (DropletRender's `passes=FILE.exr`). The host writes it as `-o FILE` writes
/// the top of the stack: its output defaults (dfxtool's `-d`, `--compression`),
/// the item's colour tags, and staged with the command's other outputs, so a
/// failed command leaves none of them behind.
struct SideOutput {
    std::string path;
    Item item;
    std::string param; ///< the parameter that named it ("passes"), for messages
};

/// Progress callback: fraction in [0, 1]. Cheap to call often.
using ProgressFn = std::function<void(double)>;

/// What an operator may use while it runs. It never prints or exits: warnings
/// and the error message are collected here and the host reports them.
struct OpContext {
    ColorContext* color = nullptr;
    int nthreads = 0; ///< 0 = all cores (OIIO convention)
    /// Region to compute; undefined = all. Only set for operators whose
    /// declaration has supports_roi.
    OIIO::ROI roi;
    /// The frame (or manifest row) being run, when the host runs a sequence
    /// (dfxtool --frames / --manifest); unset for a single run.
    std::optional<int> frame;
    ProgressFn progress;
    bool verbose = false;
    std::vector<std::string> warnings;
    std::vector<std::string> infos; ///< printed with -v (figures, iterations, ...)
    std::vector<SideOutput> side_outputs; ///< files for the host to write (on success)
    std::string error;

    void warn(std::string message) { warnings.push_back(std::move(message)); }
    void info(std::string message) { infos.push_back(std::move(message)); }
    /// Record the error and return false, so kernels can `return ctx.fail(...)`.
    bool fail(std::string message)
    {
        error = std::move(message);
        return false;
    }
    /// The seed an operator renders with: `seed` as given when there is no
    /// frame or when the user fixed it (`fixed`: the seed= modifier was given),
    /// else a hash of (seed, frame) in [0, 2^31), so every frame of a sequence
    /// has its own deterministic noise (docs/design.md, "Frames and seeds").
    unsigned seed_for_frame(unsigned seed, bool fixed) const;
    void report_progress(double fraction) const
    {
        if (progress)
            progress(fraction);
    }
};

/// The interface the host calls. `inputs` are in declaration order (deepest
/// stack entry first), already converted: colour inputs are scene-linear float,
/// data inputs are float, mesh inputs carry meshes. On success `outputs` holds
/// one Item per declared output. On failure return false with ctx.error set; an
/// operator never throws across this boundary.
class Operator {
public:
    virtual ~Operator() = default;
    virtual const OpDecl& decl() const = 0;
    virtual bool run(OpContext& ctx, const std::vector<Item>& inputs, const Params& params,
        std::vector<Item>& outputs) const = 0;
};

} // namespace dfx
