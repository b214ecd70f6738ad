# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(proxymerge
    SOURCES proxy_merge.cpp
    PLUGIN  plugin.cpp)
