# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(resting
    SOURCES resting_droplets.cpp
    PLUGIN  plugin.cpp)
