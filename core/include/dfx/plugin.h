// SPDX-License-Identifier: Apache-2.0
// What a plugin exports. Each plugin is a shared module (MODULE library) that
// defines exactly two C symbols:
//
//   int dfx_plugin_abi_version;                       == DFX_PLUGIN_ABI_VERSION
//   const dfx::PluginEntry* dfx_plugin_entry(void);   its operators
//
// The host reads the version symbol first and calls the entry point only when
// the versions match, so a plugin built against another ABI is refused with a
// message instead of crashing (after OIIO's imageioplugin.cpp).
#pragma once

#include <dfx/operator.h>

/// Bump whenever Operator, OpDecl, Item, Params or OpContext change layout.
/// 2: Params records reads of undeclared names. 3: OpContext::roi, OpDecl::supports_roi.
/// 4: OpContext::side_outputs (files an operator asks its host to write).
/// 5: OpContext::frame (with 4's side outputs).
#define DFX_PLUGIN_ABI_VERSION 5

namespace dfx {

struct PluginEntry {
    int abi_version;
    int operator_count;
    const Operator* const* operators;
};

} // namespace dfx

#define DFX_PLUGIN_EXPORT extern "C" __attribute__((visibility("default")))

template <class Op>
const dfx::Operator*
dfx_plugin_make()
{
    static const Op s_op;
    return &s_op;
}

template <class... Ops>
const dfx::PluginEntry*
dfx_plugin_make_entry()
{
    static const dfx::Operator* const s_operators[] = { dfx_plugin_make<Ops>()... };
    static const dfx::PluginEntry s_entry
        = { DFX_PLUGIN_ABI_VERSION, int(sizeof...(Ops)), s_operators };
    return &s_entry;
}

/// Declare the operators of a plugin, e.g. `DFX_PLUGIN(DifferentialCompositeOp)`.
/// Each class must be default-constructible and derive from dfx::Operator.
#define DFX_PLUGIN(...)                                                                            \
    extern "C" {                                                                                   \
    __attribute__((visibility("default"))) int dfx_plugin_abi_version = DFX_PLUGIN_ABI_VERSION;    \
    }                                                                                              \
    DFX_PLUGIN_EXPORT const dfx::PluginEntry* dfx_plugin_entry()                                   \
    {                                                                                              \
        return dfx_plugin_make_entry<__VA_ARGS__>();                                               \
    }
