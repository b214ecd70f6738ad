// SPDX-License-Identifier: Apache-2.0
#include <dfx/plugin.h>

#include "photo_env.h"

DFX_PLUGIN(dfx::PhotoEnvOp)
