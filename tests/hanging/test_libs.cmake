# The tests share fixtures (closed-form proxies) with tests/resting, which
# include the StrokeToHeightfield header.
if(TARGET dfx_op_heightfield)
    target_link_libraries(${target} PRIVATE dfx_op_heightfield)
else()
    message(FATAL_ERROR "tests/hanging need the heightfield plugin (add it to DFX_PLUGINS)")
endif()
