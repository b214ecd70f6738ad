# SPDX-License-Identifier: Apache-2.0
# The geometry benchmark also times meshing (resting, hanging) and smoothing.
dfx_bench_uses(resting hanging smooth)
target_compile_definitions(bench_heightfield PRIVATE DFX_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
