// SPDX-License-Identifier: Apache-2.0
// The SHRescale plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "sh_rescale.h"

DFX_PLUGIN(dfx::ShRescaleOp)
