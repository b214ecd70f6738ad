# SPDX-License-Identifier: Apache-2.0
# libFuzzer targets (issue 17): built with -DDFX_BUILD_FUZZERS=ON and Clang
# (Debian's clang + libfuzzer-14-dev) in the sanitizer build, build-san/
# (scripts/sanitize.sh configures it). The top-level CMakeLists.txt adds ASan,
# UBSan and coverage counters to everything then; scripts/fuzz.sh runs each
# target for a bounded time.
set(_fuzz_flags -fsanitize=fuzzer,address,undefined)
function(dfx_add_fuzzer name)
    add_executable(${name} ${name}.cpp)
    target_compile_options(${name} PRIVATE ${_fuzz_flags})
    target_link_options(${name} PRIVATE ${_fuzz_flags})
    target_link_libraries(${name} PRIVATE dfx_core ${ARGN})
endfunction()

dfx_add_fuzzer(fuzz_cli dfxtool_lib)
dfx_add_fuzzer(fuzz_metadata)
dfx_add_fuzzer(fuzz_image_input dfx_op_diffcomp)
dfx_add_fuzzer(fuzz_mesh_input)
if(TARGET dfx_op_hanging)
    dfx_add_fuzzer(fuzz_placements dfx_op_hanging)
endif()
if(TARGET dfx_op_strokesolve)
    dfx_add_fuzzer(fuzz_stroke_labels dfx_op_strokesolve)
endif()
