// SPDX-License-Identifier: Apache-2.0
// The MaterialStrokeSolve plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "stroke_solve.h"

DFX_PLUGIN(dfx::MaterialStrokeSolveOp)
