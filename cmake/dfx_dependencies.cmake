# SPDX-License-Identifier: Apache-2.0
# Debian 12 packages, with the three broken CMake package files worked around
# (docs/design.md §12).
find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)

# OpenImageIO: its target lists /usr/include/opencv4, which only exists with
# libopencv-dev; drop the entry rather than pull in OpenCV.
find_package(OpenImageIO CONFIG REQUIRED)
foreach(_prop INTERFACE_INCLUDE_DIRECTORIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES)
    get_target_property(_dirs OpenImageIO::OpenImageIO ${_prop})
    if(_dirs)
        list(FILTER _dirs EXCLUDE REGEX "opencv")
        set_target_properties(OpenImageIO::OpenImageIO PROPERTIES ${_prop} "${_dirs}")
    endif()
endforeach()

# OpenColorIO: the CMake config computes a wrong prefix; use pkg-config.
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO)

find_package(Imath CONFIG REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(embree 3 CONFIG REQUIRED)

# OpenSubdiv: the targets file names a static libosdCPU.a that is not shipped.
find_path(OSD_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
find_library(OSD_CPU_LIBRARY osdCPU REQUIRED)
add_library(dfx_opensubdiv INTERFACE)
target_include_directories(dfx_opensubdiv SYSTEM INTERFACE ${OSD_INCLUDE_DIR})
target_link_libraries(dfx_opensubdiv INTERFACE ${OSD_CPU_LIBRARY})

# nlohmann-json reads the JSON camera files (libdfx) and hanging placements.
find_package(nlohmann_json 3 REQUIRED)

# Open Asset Import reads the mesh files (.obj, .ply, .gltf, .glb) for libdfx.
find_package(assimp 5 CONFIG REQUIRED)

# The Python module: Debian's interpreter, explicitly (a pyenv or venv python3
# earlier on PATH lacks python3-numpy and python3-openimageio), and Debian's
# pybind11 through FindPython.
if(DFX_BUILD_PYTHON)
    if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
        set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
    endif()
    find_package(Python 3 REQUIRED COMPONENTS Interpreter Development.Module)
    set(PYBIND11_FINDPYTHON ON)
    find_package(pybind11 CONFIG REQUIRED)
endif()
