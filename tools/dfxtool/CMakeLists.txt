# SPDX-License-Identifier: Apache-2.0
# dfxtool: the oiiotool-style host. Lands at build/bin/dfxtool.
add_executable(dfxtool main.cpp dfxtool.cpp)
target_link_libraries(dfxtool PRIVATE dfx_core)
set_target_properties(dfxtool PROPERTIES INSTALL_RPATH "$ORIGIN/../lib")
install(TARGETS dfxtool RUNTIME DESTINATION bin)
