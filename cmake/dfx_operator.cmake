# SPDX-License-Identifier: Apache-2.0
# dfx_add_operator(<folder>
#     SOURCES <maths and Operator sources>     -> static library dfx_op_<folder>
#     PLUGIN  <file with DFX_PLUGIN(...)>        -> MODULE dfx_<folder>.so
#     DEPENDS <operator folders whose C++ form this one calls>
#     LIBS    <other libraries its sources use>)
#
# The static library is what unit tests and benchmarks link (the C++ form of
# the operator); the MODULE is what dfxtool loads at run time. One body, two
# ways in. Every operator links dfx_core; DEPENDS adds another operator's
# library (its headers and its kernels, e.g. GlassTemplate DEPENDS
# heightfield); LIBS are private to the operator (Eigen for strokesolve,
# OpenSubdiv for smooth): nothing else sees them. An operator whose
# dependency is left out by DFX_PLUGINS is skipped with a message.
# docs/adding-an-operator.md walks through a new folder.
function(dfx_add_operator folder)
    cmake_parse_arguments(ARG "" "PLUGIN" "SOURCES;DEPENDS;LIBS" ${ARGN})
    foreach(dep ${ARG_DEPENDS})
        if(NOT EXISTS ${PROJECT_SOURCE_DIR}/plugins/${dep}/CMakeLists.txt)
            message(FATAL_ERROR "${folder}: DEPENDS ${dep}, but plugins/${dep}/ is not an operator")
        endif()
        if(NOT DFX_PLUGINS STREQUAL "" AND NOT dep IN_LIST DFX_PLUGINS)
            message(WARNING "${folder} skipped: it DEPENDS on ${dep}, which DFX_PLUGINS leaves out")
            return()
        endif()
    endforeach()
    set(lib dfx_op_${folder})
    add_library(${lib} STATIC ${ARG_SOURCES})
    target_include_directories(${lib} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${lib} PUBLIC dfx_core)
    foreach(dep ${ARG_DEPENDS})
        # Public: this operator's headers may include the dependency's.
        target_link_libraries(${lib} PUBLIC dfx_op_${dep})
    endforeach()
    if(ARG_LIBS)
        target_link_libraries(${lib} PRIVATE ${ARG_LIBS})
    endif()

    set(mod dfx_${folder})
    add_library(${mod} MODULE ${ARG_PLUGIN})
    target_link_libraries(${mod} PRIVATE ${lib})
    set_target_properties(${mod} PROPERTIES
        PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${DFX_PLUGIN_OUTPUT_DIR}
        CXX_VISIBILITY_PRESET hidden
        # Installed in lib/dfx/plugins: the libraries they need beyond the
        # host's own libdfx (dfx_raytrace) are two folders up.
        INSTALL_RPATH "$ORIGIN/../..")
    install(TARGETS ${mod} LIBRARY DESTINATION ${DFX_PLUGIN_INSTALL_DIR})
    set_property(GLOBAL APPEND PROPERTY DFX_OPERATOR_FOLDERS ${folder})
endfunction()
