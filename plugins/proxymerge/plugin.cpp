// SPDX-License-Identifier: Apache-2.0
// The proxy-merge plugin: two operators on PROXY images, one ABI version.
#include <dfx/plugin.h>

#include "proxy_merge.h"

DFX_PLUGIN(dfx::ProxyMaskOp, dfx::ProxyMergeOp)
