// SPDX-License-Identifier: Apache-2.0
// The ProxyGeometry plugin: one entry point, one ABI version.
#include <dfx/plugin.h>

#include "proxy_geometry.h"

DFX_PLUGIN(dfx::ProxyGeometryOp)
