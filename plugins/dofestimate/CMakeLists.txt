# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(dofestimate
    SOURCES dof_estimate.cpp
    PLUGIN  plugin.cpp)
