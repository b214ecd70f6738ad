# SPDX-License-Identifier: Apache-2.0
# dfxtool: the oiiotool-style host. Lands at build/bin/dfxtool.
# The stack machine is a static library so tests can reach its grammar
# (modifier parsing, frame patterns) directly.
# frames.cpp: frame ranges, patterns and manifests; farm.cpp: --farm (Slurm and
# local workers). Manifests (JSON) and the farm's plan need nlohmann-json.
if(NOT TARGET nlohmann_json::nlohmann_json)
    message(FATAL_ERROR "dfxtool needs nlohmann-json (Debian: nlohmann-json3-dev) for "
                        "--manifest and --farm")
endif()
add_library(dfxtool_lib STATIC dfxtool.cpp frames.cpp farm.cpp commands_io.cpp)
target_include_directories(dfxtool_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dfxtool_lib PUBLIC dfx_core PRIVATE nlohmann_json::nlohmann_json)
add_executable(dfxtool main.cpp)
target_link_libraries(dfxtool PRIVATE dfxtool_lib)
set_target_properties(dfxtool PROPERTIES INSTALL_RPATH "$ORIGIN/../lib")
install(TARGETS dfxtool RUNTIME DESTINATION bin)
