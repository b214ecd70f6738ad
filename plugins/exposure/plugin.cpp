// SPDX-License-Identifier: Apache-2.0
// The Exposure plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "exposure.h"

DFX_PLUGIN(dfx::ExposureOp)
