# The tests build real height fields with StrokeToHeightfield.
if(TARGET dfx_op_heightfield)
    target_link_libraries(${target} PRIVATE dfx_op_heightfield)
else()
    message(FATAL_ERROR "tests/${child} need the heightfield plugin (add it to DFX_PLUGINS)")
endif()
