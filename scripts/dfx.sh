#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# DropletFX set-up on a fresh Debian 12 machine (run as root), in one command:
#
#   bash scripts/dfx.sh demo   install what is missing, build, run the main job on samples/
#   bash scripts/dfx.sh test   install what is missing, build, run every test
#   bash scripts/dfx.sh build  install what is missing and build only
#   bash scripts/dfx.sh fuzz   also build the libFuzzer targets and run each briefly
#
# Idempotent: packages already installed are not touched, the build is
# incremental, so a second run with nothing changed takes seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
what="${1:-demo}"

packages=(
  cmake g++ make pkg-config
  libopenimageio-dev openimageio-tools
  libopencolorio-dev opencolorio-tools
  libopenexr-dev libimath-dev python3-imath libeigen3-dev
  libembree-dev libosd-dev libtbb-dev
  libgtest-dev libbenchmark-dev nlohmann-json3-dev
  libassimp-dev
  python3-numpy python3-scipy
  pybind11-dev python3-dev python3-openimageio
)
# The test suite also checks against an independent renderer (Blender Cycles, headless),
# that every C++ file is clang-format clean (scripts/check_format.sh), and runs the
# Python module's tests with pytest (python/tests).
# The farm's test runs a real Slurm scheduler on localhost (tests/cli/farm_slurm.sh):
# munged, slurmctld and slurmd, and the sbatch/squeue/sinfo clients.
[ "$what" = "test" ] && packages+=(blender clang-format-14 python3-pytest slurm-wlm slurm-client munge)
# The sanitizer build (scripts/sanitize.sh; `test` runs the suite and the main job
# under ASan + UBSan after the plain suite) and the fuzzers it also builds
# (scripts/fuzz.sh; `test` runs each briefly) need Clang and libFuzzer;
# llvm-14's llvm-symbolizer gives their reports file:line.
[ "$what" = "test" ] || [ "$what" = "fuzz" ] && packages+=(clang libfuzzer-14-dev llvm-14)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "dfx.sh: installing ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "dfx.sh: these Debian packages are missing and installing them needs root: ${missing[*]}" >&2
    exit 1
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

jobs="$(nproc 2>/dev/null || echo 2)"
werror=OFF
[ "${CI:-}" = "true" ] && werror=ON
if [ ! -f build/CMakeCache.txt ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DDFX_WERROR="$werror"
fi
cmake --build build -j"$jobs"

case "$what" in
  build) ;;
  demo)
    # Up to date when out/final.exr is newer than the samples, the host and the plugins.
    if [ -f out/final.exr ] && [ -f out/final.png ] &&
       [ -z "$(find samples build/bin/dfxtool build/lib -type f -newer out/final.exr 2>/dev/null | head -n 1)" ]; then
      echo "demo: out/final.exr and out/final.png are up to date (remove them to render again)"
    else
      bash samples/run_demo.sh
    fi
    ;;
  test)
    ctest --test-dir build --output-on-failure -j"$jobs"
    # The suite and the main job again under ASan + UBSan, in build-san/, then
    # the libFuzzer targets (fuzz/) from that build, each for a bounded time
    # (docs/design.md §14).
    bash scripts/sanitize.sh
    bash scripts/fuzz.sh "${FUZZ_SECONDS:-30}"
    ;;
  fuzz)
    # Each libFuzzer target for FUZZ_SECONDS (default 30), from build-san/.
    bash scripts/fuzz.sh "${FUZZ_SECONDS:-30}"
    ;;
  *)
    echo "usage: bash scripts/dfx.sh [demo|test|build|fuzz]" >&2
    exit 2
    ;;
esac
