// SPDX-License-Identifier: Apache-2.0
// The RestingDroplets plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "resting_droplets.h"

DFX_PLUGIN(dfx::RestingDropletsOp)
