# The geometry tests build real height fields with StrokeToHeightfield
# (tests/resting/droplet_fixtures.h). Link its library when the heightfield
# plugin is built, else compile its one source file into the test.
if(TARGET dfx_op_heightfield)
    target_link_libraries(${target} PRIVATE dfx_op_heightfield)
else()
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/plugins/heightfield/stroke_to_heightfield.cpp)
    target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/plugins/heightfield)
endif()
