# SPDX-License-Identifier: Apache-2.0
# libFuzzer targets (issue 17): built with -DDFX_BUILD_FUZZERS=ON and Clang
# (Debian's clang + libfuzzer-14-dev), in a build folder of their own, e.g.
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DDFX_BUILD_FUZZERS=ON \
#         -DDFX_BUILD_TESTS=OFF -DDFX_BUILD_BENCH=OFF -DDFX_PLUGINS="hanging;strokesolve;diffcomp;proxy"
# The top-level CMakeLists.txt adds -fsanitize=fuzzer-no-link,address,undefined to
# everything then; scripts/fuzz.sh builds and runs each for a bounded time.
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
if(TARGET dfx_op_hanging)
    dfx_add_fuzzer(fuzz_placements dfx_op_hanging)
endif()
if(TARGET dfx_op_strokesolve)
    dfx_add_fuzzer(fuzz_stroke_labels dfx_op_strokesolve)
endif()
