# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(grain
    SOURCES grain.cpp
    PLUGIN  plugin.cpp)
