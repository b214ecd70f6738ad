// SPDX-License-Identifier: Apache-2.0
// The DifferentialComposite plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "differential_composite.h"

DFX_PLUGIN(dfx::DifferentialCompositeOp)
