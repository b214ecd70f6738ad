#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The sanitizer build (docs/design.md §14): one Clang build in build-san/ with
# AddressSanitizer + UndefinedBehaviorSanitizer (and LeakSanitizer) of the
# host, every plugin, the tests and the libFuzzer targets (fuzz/, which
# scripts/fuzz.sh runs from this same build). No Python module (an interpreter
# would need libasan preloaded) and no benchmarks.
#
#   bash scripts/sanitize.sh [all|build]
#
#   build  configure (once) and build build-san/
#   all    (default) build, then the test suite and the main job under the
#          sanitizers
#
# Any ASan report (overflow, use after free, leak) or UBSan report fails the
# test that hit it (halt_on_error, -fno-sanitize-recover=undefined). Known
# reports in the Debian libraries we call, not in our code, are suppressed in
# scripts/sanitizers/ with the reason beside each entry.
#
# Left out of the sanitized suite, because what they time is another program:
# the Python tests (python_*), the format check, the Blender Cycles
# comparisons (*Cycles*: the minutes go to Blender) and the Slurm farm test
# (daemons); and three StrokeSolveRecovery cases that run the solver the
# others run, for many more iterations (10-20 minutes under the sanitizers).
# The plain build's suite runs all of them. LeakSanitizer checks every test
# that runs, the CLI cases included (see intercept_tls_get_addr below).
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-all}"
jobs="$(nproc 2>/dev/null || echo 2)"
if ! command -v clang++ >/dev/null ||
   ! ls /usr/lib/llvm-*/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
  echo "sanitize.sh: clang++ or libFuzzer (clang, libfuzzer-14-dev) missing" >&2
  exit 1
fi
if [ ! -f build-san/CMakeCache.txt ]; then
  # -O2 (Eigen's inner loops crawl at -O1 under the sanitizers) and line
  # tables only: stack traces with file:line at a fraction of full debug
  # info's build time.
  cmake -S . -B build-san -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -gline-tables-only -DNDEBUG" \
    -DDFX_SANITIZE=ON -DDFX_BUILD_FUZZERS=ON -DDFX_BUILD_PYTHON=OFF -DDFX_BUILD_BENCH=OFF \
    >/dev/null
fi
cmake --build build-san -j"$jobs"
[ "$what" = "build" ] && exit 0

supp="$PWD/scripts/sanitizers"
# intercept_tls_get_addr=0: the sanitizer runtime of LLVM 14 (up to 16) takes a dynamic
# TLS block whose address happens to be sizeof(a glibc 2.19 TLS header) past a page
# boundary for such a header and reads a range from it; LeakSanitizer's tracer then
# dies at exit ("Tracer caught signal 11", "has encountered a fatal error") — after
# dfxtool renders, with Embree's and TBB's threads about. Off, LeakSanitizer does not
# scan dynamic TLS blocks (a block held only from one would be reported, not missed).
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:strict_init_order=1:intercept_tls_get_addr=0:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
skip='^(format|python_.*|cli_farm_slurm)$|Cycles|StrokeSolveRecovery\.(ObjectiveNeverIncreases|StopsByThresholdOrCap|BoundsHold)$'
# Every GoogleTest program and CLI case, with LeakSanitizer.
ctest --test-dir build-san --output-on-failure -j"$jobs" -E "$skip"
# The main job, as the README runs it, with the sanitized host and plugins.
DFXTOOL="$PWD/build-san/bin/dfxtool" DFX_PLUGIN_PATH="$PWD/build-san/lib/dfx/plugins" \
  DFX_DEMO_OUT="$PWD/build-san/demo" bash samples/run_demo.sh
echo "sanitize: suite and main job clean under ASan + UBSan + LSan"
