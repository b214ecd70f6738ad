# SPDX-License-Identifier: Apache-2.0
# Every folder here is one operator (or a small family of them) with its own
# CMakeLists.txt calling dfx_add_operator(). New folders are picked up without
# editing this file.
file(GLOB _children RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT _children)
foreach(child ${_children})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt)
        if(DFX_PLUGINS STREQUAL "" OR child IN_LIST DFX_PLUGINS)
            add_subdirectory(${child})
        endif()
    endif()
endforeach()
