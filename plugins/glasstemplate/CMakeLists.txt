# SPDX-License-Identifier: Apache-2.0
# Strokes → height field is StrokeToHeightfield's code (plugins/heightfield/),
# linked here, not a copy.
dfx_add_operator(glasstemplate
    SOURCES glass_template.cpp droplet_pattern.cpp pane_render.cpp
    PLUGIN  plugin.cpp
    LIBS    dfx_op_heightfield)
