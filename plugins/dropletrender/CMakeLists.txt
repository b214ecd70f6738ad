# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(dropletrender
    SOURCES droplet_render.cpp droplet_render_op.cpp environment.cpp
    PLUGIN  plugin.cpp
    LIBS    embree TBB::tbb)
