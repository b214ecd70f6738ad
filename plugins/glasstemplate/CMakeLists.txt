# SPDX-License-Identifier: Apache-2.0
# Strokes → height field is StrokeToHeightfield's code, called through its C++
# form, not a copy.
dfx_add_operator(glasstemplate
    SOURCES glass_template.cpp droplet_pattern.cpp pane_render.cpp
    PLUGIN  plugin.cpp
    DEPENDS heightfield)
