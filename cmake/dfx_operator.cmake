# SPDX-License-Identifier: Apache-2.0
# dfx_add_operator(<folder>
#     SOURCES <maths and Operator sources>     -> static library dfx_op_<folder>
#     PLUGIN  <file with DFX_PLUGIN(...)>        -> MODULE dfx_<folder>.so
#     LIBS    <extra libraries>)
#
# The static library is what unit tests link (the C++ form of the operator);
# the MODULE is what dfxtool loads at run time. One body, two ways in.
function(dfx_add_operator folder)
    cmake_parse_arguments(ARG "" "PLUGIN" "SOURCES;LIBS" ${ARGN})
    set(lib dfx_op_${folder})
    add_library(${lib} STATIC ${ARG_SOURCES})
    target_include_directories(${lib} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(${lib} PUBLIC dfx_core ${ARG_LIBS})

    set(mod dfx_${folder})
    add_library(${mod} MODULE ${ARG_PLUGIN})
    target_link_libraries(${mod} PRIVATE ${lib})
    set_target_properties(${mod} PROPERTIES
        PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${DFX_PLUGIN_OUTPUT_DIR}
        CXX_VISIBILITY_PRESET hidden)
    install(TARGETS ${mod} LIBRARY DESTINATION ${DFX_PLUGIN_INSTALL_DIR})
    set_property(GLOBAL APPEND PROPERTY DFX_OPERATOR_FOLDERS ${folder})
endfunction()
