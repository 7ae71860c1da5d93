#!/usr/bin/env bash
# High-resolution captures, for docs/benchmarks.md: wall time, stage times and peak memory of
# one photo captured at 256, 1024 and 2048 px,
#   a) offline: `flashmat capture PHOTO --resolution R --threads 2`, RUNS times each (median
#      wall time and stages, largest peak RSS from /usr/bin/time);
#   b) through the server: flashmat-server on 127.0.0.1 (a free port, a temporary SQLite
#      database, the torch engine, 1 worker, 2 threads), `flashmat upload --resolution R -o`,
#      RUNS times each; the capture's own stage times, and the server's peak resident memory
#      (VmHWM) after all of them.
# PHOTO defaults to a synthetic 3072x3072 flash photo from flashmat-synth (its crop at the
# default phone field of view holds 2068 px); pass a phone JPEG to measure a real one.
# Uses models/default.safetensors. Builds nothing: BUILD must hold client/flashmat,
# client/flashmat-capture, server/flashmat-server, core/flashmat-synth. Loopback only; the
# server and the temporary folder are cleaned up on any exit.
#
# usage: bench/highres_bench.sh [BUILD [PHOTO]]          BUILD defaults to build
# environment (defaults): RUNS=3, RESOLUTIONS="256 1024 2048", HUGE_PAGES=1 (glibc's
# transparent huge pages for large blocks in every process, as deploy/systemd sets them for
# the server and `flashmat capture` for its helper; 0 measures without them)
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
RUNS=${RUNS:-3}
RESOLUTIONS=${RESOLUTIONS:-256 1024 2048}
HUGE_PAGES=${HUGE_PAGES:-1}
export GLIBC_TUNABLES="glibc.malloc.hugetlb=$HUGE_PAGES"
client_bin=$build/client/flashmat
server_bin=$build/server/flashmat-server
synth_bin=$build/core/flashmat-synth
for b in "$client_bin" "$build/client/flashmat-capture" "$server_bin" "$synth_bin"; do
  [ -x "$b" ] || { echo "highres_bench: $b is missing; build it first" >&2; exit 2; }
done
model=$root/models/default.safetensors
[ -f "$model" ] || { echo "highres_bench: $model is missing" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/flashmat-highres-bench-XXXXXX")
server_pid=""
cleanup() {
  local status=$?
  trap - EXIT INT TERM
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2> /dev/null; then
    kill -TERM "$server_pid" 2> /dev/null || true
    for _ in $(seq 1 100); do
      kill -0 "$server_pid" 2> /dev/null || break
      sleep 0.1
    done
    kill -KILL "$server_pid" 2> /dev/null || true
    wait "$server_pid" 2> /dev/null || true
  fi
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
fail() { echo "highres_bench: $*" >&2; exit 1; }

if [ -n "${2:-}" ]; then
  photo=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")
  photo_label=$(basename "$2")
else
  timeout 300 "$synth_bin" --count 1 --seed 11 --photos --quiet --size 3072 --out "$work/photo" \
    > /dev/null || fail "flashmat-synth failed"
  photos=("$work"/photo/*.jpg)
  photo=${photos[0]}
  photo_label="synthetic 3072x3072 JPEG (flashmat-synth --seed 11)"
fi

# A stage's milliseconds from a capture.json ("" when absent).
stage() { sed -n "/\"timings_ms\"/,/}/s/.*\"$2\": \\([0-9.]*\\).*/\\1/p" "$1" | head -n 1; }
median() { sort -g | awk '{ v[NR] = $1 } END { if (NR) printf "%.0f", v[int((NR + 1) / 2)] }'; }
largest() { sort -g | tail -n 1; }

echo "Photo: $photo_label. Model: models/default.safetensors. Runs per row: $RUNS." \
  "Huge pages (glibc.malloc.hugetlb): $HUGE_PAGES."
echo
echo "| path | resolution | wall s (median) | prepare ms | inference ms | upsample ms | total ms | peak memory |"
echo "|---|---|---|---|---|---|---|---|"
for r in $RESOLUTIONS; do
  : > "$work/wall" ; : > "$work/rss"
  for s in prepare inference upsample total; do : > "$work/$s"; done
  for i in $(seq 1 "$RUNS"); do
    rm -rf "$work/out"
    /usr/bin/time -f "%e %M" -o "$work/time" timeout 300 "$client_bin" capture "$photo" \
      -o "$work/out" --resolution "$r" --threads 2 --model "$model" > /dev/null ||
      fail "flashmat capture at $r failed"
    awk '{ print $1 }' "$work/time" >> "$work/wall"
    awk '{ print $2 }' "$work/time" >> "$work/rss"
    for s in prepare inference upsample total; do
      v=$(stage "$work/out/capture.json" "$s"); echo "${v:-0}" >> "$work/$s"
    done
  done
  printf "| flashmat capture | %s | %s | %s | %s | %s | %s | %s MB |\n" "$r" \
    "$(sort -g "$work/wall" | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }')" \
    "$(median < "$work/prepare")" "$(median < "$work/inference")" \
    "$(median < "$work/upsample")" "$(median < "$work/total")" \
    "$(( $(largest < "$work/rss") / 1024 ))"
done

"$server_bin" --host 127.0.0.1 --port 0 --port-file "$work/port" --db "$work/captures.db" \
  --engine torch --model "$model" --workers 1 --threads 2 2> "$work/server.log" &
server_pid=$!
for _ in $(seq 1 600); do
  [ -s "$work/port" ] && curl -fs --max-time 5 "http://127.0.0.1:$(cat "$work/port")/readyz" \
    > /dev/null && break
  kill -0 "$server_pid" 2> /dev/null || fail "the server exited while starting"
  sleep 0.1
done
export FLASHMAT_URL="http://127.0.0.1:$(cat "$work/port")"
for r in $RESOLUTIONS; do
  : > "$work/wall"
  for s in prepare inference upsample encode total; do : > "$work/$s"; done
  for i in $(seq 1 "$RUNS"); do
    rm -rf "$work/out"
    # A new capture each run (the same photo and parameters would be the stored one): the
    # field of view a hundredth of a degree apart, the crop a few pixels.
    start=$(date +%s.%N)
    timeout 600 "$client_bin" upload "$photo" --resolution "$r" --fov "69.4$i" \
      -o "$work/out" --wait-timeout 540 > /dev/null || fail "upload at $r failed"
    echo "$(date +%s.%N) - $start" | bc >> "$work/wall"
    for s in prepare inference upsample encode total; do
      v=$(stage "$(find "$work/out" -name capture.json | head -n 1)" "$s"); echo "${v:-0}" >> "$work/$s"
    done
  done
  printf "| server (1 worker), upload to maps on disk | %s | %s | %s | %s | %s | %s (encode %s) | |\n" \
    "$r" "$(sort -g "$work/wall" | awk '{ v[NR] = $1 } END { printf "%.1f", v[int((NR + 1) / 2)] }')" \
    "$(median < "$work/prepare")" "$(median < "$work/inference")" \
    "$(median < "$work/upsample")" "$(median < "$work/total")" "$(median < "$work/encode")"
done
hwm=$(awk '/VmHWM/ { print int($2 / 1024) }' "/proc/$server_pid/status")
echo "| server peak resident memory after all of them | | | | | | | $hwm MB |"
echo
echo "Machine: $(nproc) cores, $(awk '/MemTotal/ { print int($2 / 1048576) }' /proc/meminfo) GB;" \
  "$(date -u +%F); command: RUNS=$RUNS bench/highres_bench.sh ${1:-build} ${2:-}"
