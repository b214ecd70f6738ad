// SPDX-License-Identifier: Apache-2.0
// The Grain plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "grain.h"

DFX_PLUGIN(dfx::GrainOp)
