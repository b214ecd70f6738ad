# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(heightfield
    SOURCES stroke_to_heightfield.cpp edt.cpp
    PLUGIN  plugin.cpp)
