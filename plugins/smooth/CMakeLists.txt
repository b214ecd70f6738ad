# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(smooth
    SOURCES smooth_meshes.cpp
    PLUGIN  plugin.cpp)
