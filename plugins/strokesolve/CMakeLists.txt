# SPDX-License-Identifier: Apache-2.0
dfx_add_operator(strokesolve
    SOURCES light_lsq.cpp material_qp.cpp sun_search.cpp stroke_solve.cpp stroke_solve_op.cpp
    PLUGIN  plugin.cpp
    DEPENDS photoenv
    LIBS    Eigen3::Eigen dfx_raytrace)
