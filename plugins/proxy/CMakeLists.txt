# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(proxy
    SOURCES proxy_geometry.cpp
    PLUGIN  plugin.cpp)
