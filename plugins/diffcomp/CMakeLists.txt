# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(diffcomp
    SOURCES differential_composite.cpp
    PLUGIN  plugin.cpp)
