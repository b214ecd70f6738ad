// SPDX-License-Identifier: Apache-2.0
// The DropletRender plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "droplet_render.h"

DFX_PLUGIN(dfx::DropletRenderOp)
