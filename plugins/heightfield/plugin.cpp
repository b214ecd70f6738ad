// SPDX-License-Identifier: Apache-2.0
// The StrokeToHeightfield plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "stroke_to_heightfield.h"

DFX_PLUGIN(dfx::StrokeToHeightfieldOp)
