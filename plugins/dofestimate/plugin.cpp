// SPDX-License-Identifier: Apache-2.0
// The DofEstimate plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "dof_estimate.h"

DFX_PLUGIN(dfx::DofEstimateOp)
