# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(dropletrender
    SOURCES droplet_render.cpp droplet_render_op.cpp environment.cpp scene.cpp paths.cpp
            photons.cpp water.cpp sky_light.cpp footprint.cpp camera_pass.cpp
            passes.cpp
    PLUGIN  plugin.cpp
    LIBS    dfx_raytrace TBB::tbb)
