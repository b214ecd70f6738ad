# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(photoenv
    SOURCES photo_env.cpp
    PLUGIN  plugin.cpp)
