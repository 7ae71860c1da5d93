#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 checkout: install dependencies, build once
# (Release, all cores), run every GoogleTest suite through CTest, then each libFuzzer target
# for FUZZ_SECONDS (20; 0 skips them) from its seeds.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}

bash "$root/deploy/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DFLASHMAT_BUILD_BENCHMARKS=OFF
cmake --build "$build" -j "$(nproc)"
cd "$build"
ctest --output-on-failure -j 1 "$@"
fuzz_seconds=${FUZZ_SECONDS:-20}
if [ "$fuzz_seconds" -gt 0 ]; then
  FUZZ_BUILD="$build-fuzz" bash "$root/fuzz/run.sh" --seconds "$fuzz_seconds"
fi
