#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 checkout: install dependencies, build once
# (Release, all cores), run every GoogleTest suite through CTest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}

bash "$root/deploy/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DFLASHMAT_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j "$(nproc)"
cd "$build"
ctest --output-on-failure -j 1 "$@"
