// SPDX-License-Identifier: Apache-2.0
// Words for an operator's declaration, shared by every text made from it:
// dfxtool's --help-op and the Python module's docstrings and signatures.
#pragma once

#include <string>

#include <dfx/operator.h>

namespace dfx {

/// "colour", "data" or "mesh".
std::string port_kind_name(PortKind kind);
/// "int", "float", "bool", "string", "float[3]", "float list" or the choices "a|b|c".
std::string param_type_name(const ParamDesc& param);
/// " range [lo, hi]" (an open end is -inf / inf) for numeric parameters with a
/// bound; "" otherwise.
std::string param_range_text(const ParamDesc& param);

} // namespace dfx
