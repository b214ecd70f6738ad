# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(glasstemplate
    SOURCES glass_template.cpp droplet_pattern.cpp pane_render.cpp heightfield_standin.cpp
    PLUGIN  plugin.cpp)
