# Core tests also reach the host's grammar, and load deliberately broken plugins.
target_link_libraries(${target} PRIVATE dfxtool_lib)
set(_bad ${PROJECT_BINARY_DIR}/tests/bad_plugins)
add_library(dfx_test_no_entry MODULE ${CMAKE_CURRENT_SOURCE_DIR}/core/fixtures/no_entry_plugin.cpp)
add_library(dfx_test_wrong_abi MODULE ${CMAKE_CURRENT_SOURCE_DIR}/core/fixtures/wrong_abi_plugin.cpp)
add_library(dfx_test_good MODULE ${CMAKE_CURRENT_SOURCE_DIR}/core/fixtures/good_plugin.cpp)
target_link_libraries(dfx_test_good PRIVATE dfx_core)
target_link_libraries(dfx_test_wrong_abi PRIVATE dfx_core)
set_target_properties(dfx_test_no_entry dfx_test_wrong_abi dfx_test_good PROPERTIES
    PREFIX "" LIBRARY_OUTPUT_DIRECTORY ${_bad})
add_dependencies(${target} dfx_test_no_entry dfx_test_wrong_abi dfx_test_good)
target_compile_definitions(${target} PRIVATE DFX_TEST_BAD_PLUGIN_DIR="${_bad}")
file(COPY ${CMAKE_CURRENT_SOURCE_DIR}/core/fixtures/text_file.so DESTINATION ${_bad})
# The ray-tracing library (raytrace_test.cpp).
target_link_libraries(${target} PRIVATE dfx_raytrace)
# zlib's crc32 re-seals the chunks of a PNG cut short on purpose (hardening_test.cpp).
find_package(ZLIB REQUIRED)
target_link_libraries(${target} PRIVATE ZLIB::ZLIB)
