target_include_directories(bench_${folder} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
