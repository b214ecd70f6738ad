# SPDX-License-Identifier: Apache-2.0
set(_hanging_libs)
if(TARGET nlohmann_json::nlohmann_json)
    set(_hanging_libs nlohmann_json::nlohmann_json)
endif()
dfx_add_operator(hanging
    SOURCES hanging_droplets.cpp hanging_mesh.cpp pendant_profile.cpp
    PLUGIN  plugin.cpp
    LIBS    ${_hanging_libs})
if(TARGET nlohmann_json::nlohmann_json)
    target_compile_definitions(dfx_op_hanging PRIVATE DFX_HAVE_JSON=1)
endif()
