# SPDX-License-Identifier: Apache-2.0
# The `dropletfx` Python module: build/python/dropletfx/ (PYTHONPATH=build/python),
# installed where Debian's python3 finds it. pybind11 and the interpreter are
# Debian's (pybind11-dev, /usr/bin/python3 with python3-numpy and
# python3-openimageio); the tests run that interpreter explicitly, never one
# found earlier on PATH.
set(DFX_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/dropletfx)

# NO_EXTRAS: no LTO or stripping (a plain -O2 module, quick to link on CI).
pybind11_add_module(dfx_python MODULE NO_EXTRAS src/dropletfx_module.cpp)
target_link_libraries(dfx_python PRIVATE dfx_core dfxtool_lib)
set_target_properties(dfx_python PROPERTIES
    OUTPUT_NAME _dropletfx
    LIBRARY_OUTPUT_DIRECTORY ${DFX_PYTHON_DIR}
    BUILD_RPATH "${PROJECT_BINARY_DIR}/lib")

# The pure-Python half, copied into the build tree (configure_file re-runs
# when a file changes).
file(GLOB _dfx_python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dropletfx/*.py)
foreach(_file ${_dfx_python_sources})
    get_filename_component(_name ${_file} NAME)
    configure_file(${_file} ${DFX_PYTHON_DIR}/${_name} COPYONLY)
endforeach()

# Install: <prefix>/lib/python3/dist-packages for /usr, else
# <prefix>/lib/python3.X/dist-packages (where Debian's site.py looks for
# /usr/local); override with -DDFX_PYTHON_INSTALL_DIR=...
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
    set(_dfx_site lib/python3/dist-packages)
else()
    set(_dfx_site lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages)
endif()
set(DFX_PYTHON_INSTALL_DIR ${_dfx_site} CACHE STRING
    "Where `cmake --install` puts the dropletfx package (relative to the prefix)")
file(RELATIVE_PATH _dfx_rpath ${CMAKE_INSTALL_PREFIX}/${DFX_PYTHON_INSTALL_DIR}/dropletfx
     ${CMAKE_INSTALL_PREFIX}/lib)
set_target_properties(dfx_python PROPERTIES INSTALL_RPATH "$ORIGIN/${_dfx_rpath}")
install(TARGETS dfx_python LIBRARY DESTINATION ${DFX_PYTHON_INSTALL_DIR}/dropletfx)
install(FILES ${_dfx_python_sources} DESTINATION ${DFX_PYTHON_INSTALL_DIR}/dropletfx)

# Tests: one ctest per python/tests/test_*.py, run by Debian's pytest.
if(DFX_BUILD_TESTS)
    file(GLOB _dfx_pytests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
    foreach(_test ${_dfx_pytests})
        get_filename_component(_name ${_test} NAME_WE)
        string(REGEX REPLACE "^test_" "" _name ${_name})
        add_test(NAME python_${_name}
            COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${_test})
        set_tests_properties(python_${_name} PROPERTIES
            ENVIRONMENT "${DFX_TEST_ENV};PYTHONPATH=${PROJECT_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1"
            TIMEOUT 600)
        if(_name STREQUAL "demo")
            # Four runs of the main job (~12 s each on an idle 2-core machine); 579 s
            # were measured with the machine at load 19, so leave room.
            set_tests_properties(python_${_name} PROPERTIES TIMEOUT 1500)
        endif()
    endforeach()
endif()
