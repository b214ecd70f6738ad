# The geometry benchmark also times meshing and smoothing (core) and the
# smoothing operator's parallel loop when its plugin is built.
if(TARGET dfx_op_smooth)
    target_link_libraries(bench_heightfield PRIVATE dfx_op_smooth)
    target_compile_definitions(bench_heightfield PRIVATE DFX_HAVE_SMOOTH_OP=1)
endif()
target_compile_definitions(bench_heightfield PRIVATE DFX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
