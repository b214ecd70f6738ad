# SPDX-License-Identifier: Apache-2.0
# dfx_core: what every plugin, the host and the tests link — only what several
# operators share (docs/design.md, "Layout"). Code one operator uses lives in
# its folder under plugins/, with its own libraries (dfx_add_operator LIBS).
file(GLOB DFX_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(dfx_core SHARED ${DFX_CORE_SOURCES})
target_include_directories(dfx_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dfx_core PUBLIC OpenImageIO::OpenImageIO PkgConfig::OCIO Imath::Imath
                                      TBB::tbb Threads::Threads ${CMAKE_DL_LIBS})
target_link_libraries(dfx_core PRIVATE assimp::assimp nlohmann_json::nlohmann_json)
target_compile_definitions(dfx_core PRIVATE
    DFX_SOURCE_OCIO_CONFIG="${PROJECT_SOURCE_DIR}/ocio_configs/dfx/config.ocio")
target_compile_definitions(dfx_core PUBLIC DFX_VERSION_STRING="${PROJECT_VERSION}")
set_target_properties(dfx_core PROPERTIES OUTPUT_NAME dfx)
install(TARGETS dfx_core LIBRARY DESTINATION lib)
install(DIRECTORY include/dfx DESTINATION include)

# dfx_raytrace: Embree for the operators that ray trace (DropletRender, and the
# sky visibility of MaterialStrokeSolve): an Embree device whose errors come
# back as values, self-releasing scenes, queries, robust ray offsets.
add_library(dfx_raytrace SHARED ${CMAKE_CURRENT_SOURCE_DIR}/src/raytrace/raytrace.cpp
                                ${CMAKE_CURRENT_SOURCE_DIR}/src/raytrace/sky_visibility.cpp)
target_link_libraries(dfx_raytrace PUBLIC dfx_core embree)
set_target_properties(dfx_raytrace PROPERTIES OUTPUT_NAME dfx_raytrace)
install(TARGETS dfx_raytrace LIBRARY DESTINATION lib)
