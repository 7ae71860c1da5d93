#!/usr/bin/env bash
# The whole test suite under sanitizers (issue 18): every target of the tree, the server and
# CLI the tests start included, built with -fsanitize and run through CTest. A report fails the
# test that caused it (UBSan halts; ASan and TSan exit non-zero).
#
# usage: deploy/sanitize.sh [asan|tsan|all] [ctest arguments...]
#   asan   AddressSanitizer + LeakSanitizer + UndefinedBehaviorSanitizer, in build-asan/
#   tsan   ThreadSanitizer, in build-tsan/, with deploy/tsan.supp
#   all    both, ASan first (the default)
# environment: FLASHMAT_SANITIZE_ROOT (where the build folders go; default the checkout),
#   FLASHMAT_SANITIZE_TARGETS (build only these, e.g. "test_service"; pair it with ctest's
#   -R, e.g. `FLASHMAT_SANITIZE_TARGETS=test_service deploy/sanitize.sh tsan -R service`)
# Debian's LibTorch, OpenCV and SQLite are not instrumented: ASan still checks every access
# our code makes, and the TSan suppressions name only races inside those libraries, whose own
# synchronisation TSan cannot see. Expect ~25 min per build on 2 cores, then the suite.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dest=${FLASHMAT_SANITIZE_ROOT:-$root}
which=${1:-all}
[ $# -gt 0 ] && shift
case "$which" in
  asan|tsan|all) ;;
  *) echo "usage: deploy/sanitize.sh [asan|tsan|all] [ctest arguments...]" >&2; exit 2 ;;
esac

run_suite() {  # name flags
  local build="$dest/build-$1"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DFLASHMAT_BUILD_BENCHMARKS=OFF -DFLASHMAT_SANITIZE="$2" > /dev/null
  local targets=()
  for t in ${FLASHMAT_SANITIZE_TARGETS:-}; do targets+=(--target "$t"); done
  cmake --build "$build" -j "$(nproc)" "${targets[@]}"
  (cd "$build" && ctest --output-on-failure -j 1 "${@:3}")
}

# Options reach the server and CLI processes the tests start through the environment.
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
if [ "$which" != tsan ]; then
  # Leak checks stay on; LibTorch's and OpenCV's process-lifetime caches are not ours.
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_init_order=1 \
  LSAN_OPTIONS=suppressions=$root/deploy/lsan.supp:print_suppressions=0 \
    run_suite asan address,undefined "$@"
fi
if [ "$which" != asan ]; then
  TSAN_OPTIONS="suppressions=$root/deploy/tsan.supp:second_deadlock_stack=1:print_suppressions=0" \
    run_suite tsan thread "$@"
fi
echo "== sanitizer suites passed: $which"
