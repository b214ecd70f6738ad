// SPDX-License-Identifier: Apache-2.0
// The SmoothMeshes plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "smooth_meshes.h"

DFX_PLUGIN(dfx::SmoothMeshesOp)
