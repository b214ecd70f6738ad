# SPDX-License-Identifier: Apache-2.0
target_compile_definitions(bench_shrescale PRIVATE DFX_BENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
