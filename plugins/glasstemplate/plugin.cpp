// SPDX-License-Identifier: Apache-2.0
// The GlassTemplate plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "glass_template.h"

DFX_PLUGIN(dfx::GlassTemplateOp)
