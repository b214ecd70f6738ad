# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(smooth
    SOURCES smooth_meshes.cpp subdivision.cpp
    PLUGIN  plugin.cpp
    LIBS    dfx_opensubdiv)
