# SPDX-License-Identifier: Apache-2.0
# One GoogleTest binary per folder under tests/ (tests/core -> dfx_core_tests,
# tests/<operator folder> -> dfx_<folder>_tests linking dfx_op_<folder>), and
# shell-driven CLI cases in tests/cli/*.sh. Folders are found by glob, so an
# operator's tests need no edit here. Tests link operator libraries, never an
# operator's sources.
find_package(GTest REQUIRED)
include(GoogleTest)

# In a folder's test_libs.cmake: the other operators whose C++ forms its tests
# call (e.g. fixtures that build real height fields). A folder whose operators
# are not all built (DFX_PLUGINS) is skipped with a message.
macro(dfx_test_uses)
    foreach(_op ${ARGN})
        if(TARGET dfx_op_${_op})
            target_link_libraries(${target} PRIVATE dfx_op_${_op})
        else()
            list(APPEND _dfx_test_missing ${_op})
        endif()
    endforeach()
endmacro()

set(DFX_TEST_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)
# DFX_TEST_ENV (the environment every test runs in) is set in the top CMakeLists.txt.

# A folder's tests: tests/<folder>/*_test.cpp and, beside the operator's own
# sources, plugins/<folder>/*_test.cpp (an operator can be one folder).
get_property(_op_folders GLOBAL PROPERTY DFX_OPERATOR_FOLDERS)
file(GLOB _children RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(APPEND _children ${_op_folders})
list(REMOVE_DUPLICATES _children)
list(SORT _children)
foreach(child ${_children})
    file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/*_test.cpp
                                         ${PROJECT_SOURCE_DIR}/plugins/${child}/*_test.cpp)
    if(NOT _sources)
        continue()
    endif()
    if(NOT child STREQUAL "core" AND NOT child IN_LIST _op_folders)
        continue()  # operator not built (DFX_PLUGINS)
    endif()
    set(target dfx_${child}_tests)
    add_executable(${target} ${_sources})
    target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/common)
    target_link_libraries(${target} PRIVATE dfx_core GTest::gtest GTest::gtest_main)
    if(TARGET dfx_op_${child})
        target_link_libraries(${target} PRIVATE dfx_op_${child})
    endif()
    # Extra libraries a test folder needs (e.g. another operator's library).
    set(_dfx_test_missing)
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/test_libs.cmake)
        include(${CMAKE_CURRENT_SOURCE_DIR}/${child}/test_libs.cmake)
    endif()
    if(_dfx_test_missing)
        message(STATUS "tests/${child} skipped: they use the operators ${_dfx_test_missing}, "
                       "which DFX_PLUGINS leaves out")
        set_target_properties(${target} PROPERTIES EXCLUDE_FROM_ALL TRUE)
        continue()
    endif()
    target_compile_definitions(${target} PRIVATE
        DFX_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
        DFX_BUILD_DIR="${PROJECT_BINARY_DIR}"
        DFX_TEST_OCIO_CONFIG="${PROJECT_SOURCE_DIR}/ocio_configs/dfx/config.ocio")
    add_dependencies(${target} dfxtool)
    gtest_discover_tests(${target} PROPERTIES ENVIRONMENT "${DFX_TEST_ENV}" DISCOVERY_TIMEOUT 60)
endforeach()

# CLI cases: each tests/cli/<name>.sh runs with the built dfxtool and exits 0 on success.
file(GLOB _cli_cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.sh)
# Under ASan + UBSan every dfxtool run is a few times slower.
set(_cli_timeout 300)
if(DFX_SANITIZE)
    set(_cli_timeout 1200)
endif()
foreach(case ${_cli_cases})
    get_filename_component(name ${case} NAME_WE)
    add_test(NAME cli_${name} COMMAND bash ${case} ${PROJECT_BINARY_DIR}/bin/dfxtool)
    # Exit 77: skipped (a case whose independent tool, e.g. Blender, is absent).
    set_tests_properties(cli_${name} PROPERTIES ENVIRONMENT "${DFX_TEST_ENV}"
                                                TIMEOUT ${_cli_timeout} SKIP_RETURN_CODE 77)
endforeach()
# The Slurm case starts munged, slurmctld and slurmd itself; where it cannot (not
# installed, not root) it says why and exits 77: skipped, not passed.
set_tests_properties(cli_farm_slurm PROPERTIES SKIP_RETURN_CODE 77)

# One formatter: every C++ file clang-format clean (scripts/check_format.sh; skipped,
# exit 77, when clang-format 14 is not installed).
add_test(NAME format COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/check_format.sh)
set_tests_properties(format PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
