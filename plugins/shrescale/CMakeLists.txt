# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(shrescale
    SOURCES sh_rescale.cpp
    PLUGIN  plugin.cpp)
