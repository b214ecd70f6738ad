# SPDX-License-Identifier: Apache-2.0
# bench_dropletrender: raw Embree loops next to the tracer, and the test scenes.
target_link_libraries(bench_${folder} PRIVATE embree)
target_compile_definitions(bench_${folder} PRIVATE DFX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Scene b's panorama gets SHRescale's sun + sky split, as in a real chain.
target_link_libraries(bench_${folder} PRIVATE dfx_op_shrescale)
target_include_directories(bench_${folder} PRIVATE ${PROJECT_SOURCE_DIR}/plugins/shrescale)
