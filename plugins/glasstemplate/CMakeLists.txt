# SPDX-License-Identifier: Apache-2.0
# Strokes → height field is StrokeToHeightfield's code (plugins/heightfield/),
# linked here, not a copy; so GlassTemplate needs that operator built too.
if(NOT DFX_PLUGINS STREQUAL "" AND NOT "heightfield" IN_LIST DFX_PLUGINS)
    message(WARNING "glasstemplate skipped: it links dfx_op_heightfield, add heightfield to DFX_PLUGINS")
    return()
endif()
dfx_add_operator(glasstemplate
    SOURCES glass_template.cpp droplet_pattern.cpp pane_render.cpp
    PLUGIN  plugin.cpp
    LIBS    dfx_op_heightfield)
