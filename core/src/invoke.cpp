// SPDX-License-Identifier: Apache-2.0
#include <dfx/invoke.h>

#include <exception>

#include <OpenImageIO/strutil.h>

#include <dfx/color.h>
#include <dfx/image_io.h>

using OIIO::Strutil::fmt::format;

namespace dfx {

bool
make_params(const OpDecl& decl, const std::vector<ParamText>& given,
    const std::vector<std::string>& positional, Params& params, std::vector<std::string>& unknown,
    std::string* error)
{
    for (const auto& [name, value] : given) {
        if (!decl.find_param(name)) {
            unknown.push_back(name);
            continue;
        }
        if (!params.set(name, value, error))
            return false;
    }
    for (size_t k = 0; k < decl.positional.size() && k < positional.size(); ++k)
        if (!params.set(decl.positional[k], positional[k], error))
            return false;
    return true;
}

std::string
known_params_text(const OpDecl& decl)
{
    std::vector<std::string> names;
    for (const ParamDesc& p : decl.params)
        names.push_back(p.name);
    return names.empty() ? std::string("none") : OIIO::Strutil::join(names, ", ");
}

std::string
kind_mismatch(const PortDesc& port, const Item& item)
{
    const bool want_mesh = port.kind == PortKind::Mesh;
    if (want_mesh == item.is_mesh())
        return {};
    return format("input '{}' must be {}, but '{}' is {}", port.name,
        want_mesh ? "a mesh list" : "an image", item.source,
        item.is_mesh() ? "a mesh list" : "an image");
}

bool
take_inputs(const OpDecl& decl, const std::vector<Item>& stack, std::vector<Item>& inputs,
    size_t& depth, std::string* error, const std::string& stack_noun)
{
    auto fail = [&](std::string why) {
        if (error)
            *error = std::move(why);
        return false;
    };
    inputs.assign(decl.inputs.size(), Item());
    depth = stack.size();
    for (int k = int(decl.inputs.size()) - 1; k >= 0; --k) {
        const PortDesc& port = decl.inputs[size_t(k)];
        if (depth == 0) {
            if (port.optional)
                continue;
            std::vector<std::string> names;
            for (const PortDesc& p : decl.inputs)
                names.push_back(p.name + (p.optional ? "?" : ""));
            const int required = decl.required_input_count();
            return fail(
                format("needs {} input{} ({}), {} has {}", required, required > 1 ? "s" : "",
                    OIIO::Strutil::join(names, ", "), stack_noun, stack.size()));
        }
        const Item& candidate = stack[depth - 1];
        const std::string mismatch = kind_mismatch(port, candidate);
        if (!mismatch.empty()) {
            if (port.optional)
                continue;
            return fail(mismatch);
        }
        inputs[size_t(k)] = candidate;
        --depth;
    }
    return true;
}

namespace {

bool
is_present(const Item& item)
{
    return item.image != nullptr || item.meshes != nullptr;
}

void
copy_windows(OIIO::ImageSpec& dst, const OIIO::ImageSpec& src)
{
    dst.x = src.x, dst.y = src.y, dst.z = src.z;
    dst.full_x = src.full_x, dst.full_y = src.full_y, dst.full_z = src.full_z;
    dst.full_width = src.full_width, dst.full_height = src.full_height;
    dst.full_depth = src.full_depth;
}

bool
same_windows(const OIIO::ImageSpec& a, const OIIO::ImageSpec& b)
{
    return a.x == b.x && a.y == b.y && a.full_x == b.full_x && a.full_y == b.full_y
        && a.full_width == b.full_width && a.full_height == b.full_height;
}

/// What comes in goes out: pass-through outputs are the inputs as given,
/// windows follow the first image input, colour goes back to the first colour
/// input's linear space (run_operator).
bool
carry_through(const OpDecl& decl, const std::vector<Item>& given,
    const std::vector<Item>& converted, const ColorContext& color, int nthreads,
    std::vector<Item>& outputs, std::string* error)
{
    const Item* reference = nullptr;
    std::string colour_space;
    for (size_t k = 0; k < given.size(); ++k) {
        if (!given[k].image)
            continue;
        if (!reference)
            reference = &given[k];
        if (colour_space.empty() && decl.inputs[k].kind == PortKind::Colour && !given[k].is_data
            && !color.is_data(given[k].colorspace))
            colour_space = color.resolve(given[k].colorspace);
    }
    // Only a scene-linear space comes back: an sRGB JPEG photo gives
    // scene-linear results, as before.
    if (!colour_space.empty()
        && (colour_space == color.scene_linear() || !color.is_linear(colour_space)))
        colour_space.clear();
    for (Item& out : outputs) {
        if (!out.image)
            continue;
        // A passed-through input that would be converted back to the space it
        // came in is that input as given (bit for bit, not a round trip).
        bool passed_through = false;
        for (size_t k = 0; k < converted.size() && !passed_through && !colour_space.empty(); ++k)
            if (converted[k].image && out.image == converted[k].image
                && given[k].image != converted[k].image
                && color.resolve(given[k].colorspace) == colour_space) {
                out.image = given[k].image; // identity is free: the input untouched
                out.colorspace = given[k].colorspace;
                out.is_data = given[k].is_data;
                passed_through = true;
            }
        if (passed_through)
            continue;
        const OIIO::ImageSpec& ref = reference ? reference->image->spec() : out.image->spec();
        const OIIO::ImageSpec& spec = out.image->spec();
        if (reference && spec.width == ref.width && spec.height == ref.height
            && !same_windows(spec, ref)) {
            if (out.image.use_count() > 1) { // shared with something else: copy first
                auto copy = std::make_shared<OIIO::ImageBuf>();
                copy->copy(*out.image);
                out.image = copy;
            }
            copy_windows(out.image->specmod(), ref);
        }
        if (!out.is_data && !colour_space.empty() && out.colorspace == color.scene_linear()) {
            auto back = std::make_shared<OIIO::ImageBuf>();
            if (!color.convert(*back, *out.image, out.colorspace, colour_space, error, nthreads))
                return false;
            out.image = back;
            out.colorspace = colour_space;
        }
    }
    return true;
}

} // namespace

bool
run_operator(const Operator& op, std::vector<Item> inputs, const Params& params,
    const RunOptions& options, std::vector<Item>& outputs, RunReport& report)
{
    const OpDecl& decl = op.decl();
    auto fail = [&](std::string why) {
        report.error = std::move(why);
        return false;
    };
    if (!options.color)
        return fail("internal error: no colour configuration");
    if (inputs.size() != decl.inputs.size())
        return fail(format(
            "internal error: {} inputs given, {} declared", inputs.size(), decl.inputs.size()));
    if (options.roi.defined() && !decl.supports_roi)
        return fail(decl.name + " works on whole images: a region (ROI) is not supported");

    // Inputs: colour to scene-linear float, data to float.
    const std::vector<Item> given = inputs;
    for (size_t k = 0; k < inputs.size(); ++k) {
        const PortDesc& port = decl.inputs[k];
        if (!is_present(inputs[k])) {
            if (port.optional)
                continue;
            return fail("input '" + port.name + "' is missing");
        }
        const std::string mismatch = kind_mismatch(port, inputs[k]);
        if (!mismatch.empty())
            return fail(mismatch);
        std::string why;
        bool ok = true;
        if (port.kind == PortKind::Colour)
            ok = ensure_scene_linear(inputs[k], *options.color, &why, options.nthreads);
        else if (port.kind == PortKind::Data)
            ok = ensure_float_data(inputs[k], &why);
        if (!ok)
            return fail("input '" + port.name + "': " + why);
    }

    OpContext ctx;
    ctx.color = options.color;
    ctx.nthreads = options.nthreads;
    ctx.roi = options.roi;
    ctx.frame = options.frame;
    ctx.verbose = options.verbose;
    ctx.progress = options.progress;
    outputs.clear();
    bool ok = false;
    try {
        ok = op.run(ctx, inputs, params, outputs);
    } catch (const std::exception& e) {
        ok = false;
        ctx.error = std::string("unexpected exception: ") + e.what();
    } catch (...) {
        ok = false;
        ctx.error = "unexpected exception";
    }
    if (ok && !params.undeclared_reads().empty())
        return fail("internal error: the operator read the undeclared parameter(s) "
            + OIIO::Strutil::join(params.undeclared_reads(), ", ")
            + " (a misspelt name in its code)");
    report.warnings = ctx.warnings;
    report.infos = ctx.infos;
    if (!ok) {
        outputs.clear();
        return fail(ctx.error.empty() ? "failed" : ctx.error);
    }

    auto tag = [&](Item& out) {
        if (out.source.empty())
            out.source = "--" + decl.verb;
        if (out.image && !out.is_data && out.colorspace.empty())
            out.colorspace = options.color->scene_linear();
    };
    for (Item& out : outputs)
        tag(out);
    std::string why;
    if (!carry_through(decl, given, inputs, *options.color, options.nthreads, outputs, &why))
        return fail(why);
    report.side_outputs = std::move(ctx.side_outputs);
    for (SideOutput& side : report.side_outputs)
        tag(side.item);
    return true;
}

} // namespace dfx
