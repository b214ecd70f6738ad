// SPDX-License-Identifier: Apache-2.0
// The HangingDropletGen plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "hanging_droplets.h"

DFX_PLUGIN(dfx::HangingDropletGenOp)
