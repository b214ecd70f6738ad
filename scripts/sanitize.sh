#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The test suite and the main job under AddressSanitizer + UndefinedBehaviorSanitizer,
# in build-san/ (GCC, RelWithDebInfo, -DDFX_SANITIZE=ON; no Python module or
# benchmarks: a Python interpreter would need libasan preloaded):
#
#   bash scripts/sanitize.sh
#
# Any ASan report (overflow, use after free, leak) or UBSan report fails the test
# that hit it (halt_on_error, -fno-sanitize-recover=undefined). Known reports in
# the Debian libraries we call, not in our code, are suppressed in
# scripts/sanitizers/ with the reason beside each entry (docs/design.md §14).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="$(nproc 2>/dev/null || echo 2)"
if [ ! -f build-san/CMakeCache.txt ]; then
  cmake -S . -B build-san -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDFX_SANITIZE=ON \
    -DDFX_BUILD_PYTHON=OFF -DDFX_BUILD_BENCH=OFF >/dev/null
fi
cmake --build build-san -j"$jobs"
supp="$PWD/scripts/sanitizers"
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:strict_init_order=1:suppressions=$supp/asan.supp"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
ctest --test-dir build-san --output-on-failure -j"$jobs" -E '^format$'
# The main job, as the README runs it, with the sanitized host and plugins.
DFXTOOL="$PWD/build-san/bin/dfxtool" DFX_PLUGIN_PATH="$PWD/build-san/lib/dfx/plugins" \
  DFX_DEMO_OUT="$PWD/build-san/demo" bash samples/run_demo.sh
echo "sanitize: suite and main job clean under ASan + UBSan"
