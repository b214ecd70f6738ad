# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(exposure
    SOURCES exposure.cpp
    PLUGIN  plugin.cpp)
