#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/CMakeLists.txt, clang + ASan + UBSan) and runs each one
# from the committed seeds (fuzz/seeds/<target>/, copied: the seeds are never modified).
#
# usage: fuzz/run.sh [--runs N | --seconds S] [TARGET...]
#   --seconds S   run each target for S seconds (default 30; what .ci/run uses)
#   --runs N      run each target for N inputs (the bar: fuzz/run.sh --runs 1000000)
#   TARGET        photo, params, safetensors, dataset (default: all four)
# environment: FUZZ_BUILD (default build-fuzz), FUZZ_OUT (keep the grown corpora and any
#   crashing input there; default a temporary folder, removed unless something crashed)
# Exits non-zero when a target crashes, leaks, trips a sanitizer or times out on one input;
# the reproducer is printed and kept under FUZZ_OUT.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FUZZ_BUILD:-$root/build-fuzz}
limit=(-max_total_time=30)
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) limit=(-runs="$2"); shift 2 ;;
    --seconds) limit=(-max_total_time="$2"); shift 2 ;;
    photo|params|safetensors|dataset) targets+=("$1"); shift ;;
    *) echo "usage: fuzz/run.sh [--runs N | --seconds S] [photo|params|safetensors|dataset...]" >&2; exit 2 ;;
  esac
done
[ ${#targets[@]} -gt 0 ] || targets=(photo params safetensors dataset)

CXX=${CXX:-clang++} cmake -S "$root/fuzz" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
# Quiet unless it fails: then the build's own output says why.
cmake --build "$build" -j 2 > "$build/build.log" || { cat "$build/build.log" >&2; exit 1; }

out=${FUZZ_OUT:-$(mktemp -d)}
declare -A max_len=([photo]=65536 [params]=512 [safetensors]=4096 [dataset]=65536)
status=0
for t in "${targets[@]}"; do
  mkdir -p "$out/$t/corpus" "$out/$t/crashes"
  cp "$root/fuzz/seeds/$t/"* "$out/$t/corpus/"
  echo "== $t (${limit[*]})"
  if ! "$build/${t}_fuzz" "${limit[@]}" -max_len="${max_len[$t]}" -timeout=10 \
       -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$out/$t/crashes/" \
       "$out/$t/corpus" 2> "$out/$t/log.txt"; then
    status=1
    tail -n 40 "$out/$t/log.txt"
    echo "== $t FAILED; reproducer(s): $(ls "$out/$t/crashes/")"
  else
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb" "$out/$t/log.txt" | tr '\n' ' '
    echo
  fi
done
if [ "$status" -eq 0 ] && [ -z "${FUZZ_OUT:-}" ]; then rm -rf "$out"; else echo "kept: $out"; fi
exit $status
