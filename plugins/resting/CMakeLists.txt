# SPDX-License-Identifier: Apache-2.0
# The mesher ramps rim heights by the exact EDT of each droplet's mask
# (StrokeToHeightfield's edt.h), so it depends on that operator.
dfx_add_operator(resting
    SOURCES resting_droplets.cpp resting_mesh.cpp
    PLUGIN  plugin.cpp
    DEPENDS heightfield)
