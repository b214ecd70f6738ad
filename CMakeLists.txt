# SPDX-License-Identifier: Apache-2.0
# DropletFX — ray-traced water droplets for photographs, as OIIO/OCIO operators.
cmake_minimum_required(VERSION 3.20)
project(DropletFX VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DFX_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(DFX_BUILD_TESTS "Build the GoogleTest suites" ON)
option(DFX_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(DFX_BUILD_PYTHON "Build the dropletfx Python module (pybind11-dev, python3-dev)" ON)
# libFuzzer targets under fuzz/ (Clang only; scripts/fuzz.sh configures a build
# folder of its own): everything is then built with ASan + UBSan + fuzzer coverage.
option(DFX_BUILD_FUZZERS "Build the libFuzzer targets (Clang)" OFF)
# AddressSanitizer + UndefinedBehaviorSanitizer on everything (GCC or Clang), for
# the sanitizer pass of the test suite (scripts/sanitize.sh, a build folder of
# its own). Any UB report aborts the test that hit it.
option(DFX_SANITIZE "Build with -fsanitize=address,undefined" OFF)
# Restrict which plugins are built (a ;-list of folder names under plugins/).
# Empty = all. Handy while one operator is under construction.
set(DFX_PLUGINS "" CACHE STRING "Plugins to build (empty = all)")

# Everything lands in build/{bin,lib}; plugins in build/lib/dfx/plugins, the
# bundled OCIO config in build/share/dfx/ocio_configs — the same layout as an
# install, so the host finds both relative to its own executable.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(DFX_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR}/lib/dfx/plugins)
set(DFX_PLUGIN_INSTALL_DIR lib/dfx/plugins)

include(cmake/dfx_dependencies.cmake)
include(cmake/dfx_operator.cmake)

add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-missing-field-initializers)
if(DFX_WERROR)
    add_compile_options(-Werror)
endif()
if(DFX_BUILD_FUZZERS)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
        message(FATAL_ERROR "DFX_BUILD_FUZZERS needs Clang (-DCMAKE_CXX_COMPILER=clang++)")
    endif()
    # Coverage counters in our libraries give the fuzz targets (fuzz/, linked
    # with -fsanitize=fuzzer) their feedback; everything else built here (tests,
    # dfxtool, plugins) runs as a plain ASan + UBSan build (scripts/sanitize.sh).
    # Counters only, not -fsanitize=fuzzer-no-link's comparison tracing, which
    # made the solver's numeric loops ~300x slower under the test suite.
    add_compile_options(-fsanitize=address,undefined -fsanitize-coverage=inline-8bit-counters,pc-table
        -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
    add_link_options(-fsanitize=address,undefined)
endif()

if(DFX_SANITIZE AND NOT DFX_BUILD_FUZZERS)
    add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
        -fno-omit-frame-pointer -g)
    add_link_options(-fsanitize=address,undefined)
endif()

file(COPY ${PROJECT_SOURCE_DIR}/ocio_configs/ DESTINATION ${PROJECT_BINARY_DIR}/share/dfx/ocio_configs)

add_subdirectory(core)
add_subdirectory(plugins)
add_subdirectory(tools/dfxtool)
if(DFX_BUILD_TESTS)
    enable_testing()
    # The environment of every test (GoogleTest, CLI cases, pytest).
    set(DFX_TEST_ENV
        "DFX_PLUGIN_PATH=${DFX_PLUGIN_OUTPUT_DIR}"
        "OCIO=${PROJECT_SOURCE_DIR}/ocio_configs/dfx/config.ocio"
        "DFX_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
        "DFX_BUILD_DIR=${PROJECT_BINARY_DIR}")
    add_subdirectory(tests)
endif()
if(DFX_BUILD_BENCH)
    add_subdirectory(bench)
endif()
if(DFX_BUILD_PYTHON)
    add_subdirectory(python)
endif()
if(DFX_BUILD_FUZZERS)
    add_subdirectory(fuzz)
endif()

install(DIRECTORY ocio_configs/ DESTINATION share/dfx/ocio_configs)
