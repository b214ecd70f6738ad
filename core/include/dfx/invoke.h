// SPDX-License-Identifier: Apache-2.0
// Running one operator the way every host does. dfxtool's stack machine and
// the Python module (python/) both go through these three steps, so an
// operator gets the same checks, the same input conversions and the same
// messages, and gives bit-identical results, whichever host calls it:
//
//   make_params    name=value texts -> Params, checked against the declaration
//   take_inputs    the declared inputs taken from the top of a stack of Items
//   run_operator   inputs converted (colour -> scene-linear float, data ->
//                  float), the operator run with exceptions caught, outputs tagged
//
// The host keeps what is its own: where the texts and items come from, how
// warnings are shown, progress display, what happens to the outputs.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <dfx/operator.h>

namespace dfx {

class ColorContext;

/// One parameter as typed: its name and its text ("0.3", "1,0,0", "auto").
using ParamText = std::pair<std::string, std::string>;

/// Fill `params` (made with the operator's declaration) from `given`, in
/// order, then from `positional` (decl.positional[k] = positional[k]). A name
/// the declaration lacks is not an error here: it is appended to `unknown`
/// (dfxtool warns, Python raises). False with `error` when a value is not valid
/// for its declared type or range (Params::set's message).
bool make_params(const OpDecl& decl, const std::vector<ParamText>& given,
    const std::vector<std::string>& positional, Params& params, std::vector<std::string>& unknown,
    std::string* error);

/// The declared parameter names, ", "-separated ("none" when there are none),
/// for messages about an unknown one.
std::string known_params_text(const OpDecl& decl);

/// "input 'name' must be a mesh list, but 'source' is an image" when `item`
/// is not of the kind `port` takes; "" when it is.
std::string kind_mismatch(const PortDesc& port, const Item& item);

/// The declared inputs from the top of `stack` (its last element is the top):
/// the last declared input takes the top item, the one before it the next, and
/// so on; an optional input is taken only when the next item is of its kind
/// (mesh list or image). `inputs` gets one Item per declared input (an empty
/// Item for an absent optional one) and `depth` the number of items left below
/// them. False with `error` when a required input is missing or of the wrong
/// kind; `stack_noun` names the stack in that message ("the stack").
bool take_inputs(const OpDecl& decl, const std::vector<Item>& stack, std::vector<Item>& inputs,
    size_t& depth, std::string* error, const std::string& stack_noun = "the stack");

struct RunOptions {
    ColorContext* color = nullptr; ///< required: colour inputs are converted with it
    int nthreads = 0; ///< 0 = all cores
    OIIO::ROI roi; ///< undefined = all; refused for operators without supports_roi
    std::optional<int> frame; ///< the frame of a sequence (OpContext::frame)
    bool verbose = false;
    ProgressFn progress;
};

/// What the operator said: its warnings, its infos (figures, iterations), the
/// files it asks the host to write (OpContext::side_outputs; colour items
/// without a colour space tagged scene-linear) and, on failure, the error.
struct RunReport {
    std::vector<std::string> warnings, infos;
    std::vector<SideOutput> side_outputs;
    std::string error;
};

/// Run `op` on `inputs` (one per declared input, an empty Item for an absent
/// optional one): each present input is checked against its port's kind and
/// converted (colour inputs to scene-linear float in `options.color`, data
/// inputs to float; mesh lists as they are), the operator runs with library
/// exceptions caught, a read of an undeclared parameter is an internal error.
/// On success `outputs` holds what the operator pushed, colour outputs without
/// a colour space tagged scene-linear and every output's source set ("--verb"
/// when the operator left it empty). What comes in goes out (docs/design.md
/// §16): an output that is a converted input of the space colour outputs go
/// back to is that input as given (bit for bit); an image
/// output of the first image input's data-window size gets that input's data
/// and display windows; a colour output is converted back to the colour space
/// of the first colour input when that is a linear space (ACEScg in, ACEScg
/// out). Never throws.
bool run_operator(const Operator& op, std::vector<Item> inputs, const Params& params,
    const RunOptions& options, std::vector<Item>& outputs, RunReport& report);

} // namespace dfx
