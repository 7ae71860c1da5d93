#!/usr/bin/env bash
# Inference under upload overload, for docs/benchmarks.md (issue 18's bar: captures finished
# per minute with 32 uploaders flooding the server >= 80 % of the rate without them). Starts
# flashmat-server (torch engine, the shipped model, WORKERS workers) on 127.0.0.1 and counts the
# captures its workers finish (flashmat_jobs_total{outcome="done"} in /metrics) over PHASE_S
# seconds twice, with the queue kept non-empty both times:
#   idle   E2E end-to-end clients (upload, wait until done, repeat): the workers never wait
#   flood  the same, plus UPLOADERS closed-loop uploaders of new photos (most get 503
#          queue-full once the queue is full; every one is read, hashed and refused)
# Prints both rates and their ratio. Loopback only; everything started is stopped on exit.
#
# usage: bench/overload.sh [BUILD]     environment: PHASE_S=30, WORKERS=2, E2E=4, UPLOADERS=32
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
PHASE_S=${PHASE_S:-30}
WORKERS=${WORKERS:-2}
E2E=${E2E:-4}
UPLOADERS=${UPLOADERS:-32}
FLOOD_NICE=${FLOOD_NICE:-0}
tmp=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  wait 2> /dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT INT TERM

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
url=http://127.0.0.1:$port
"$build/core/flashmat-synth" --count 1 --seed 7 --size 1024 --photos --quiet --out "$tmp/photo" > /dev/null
photo=$(ls "$tmp"/photo/*.jpg | head -1)
"$build/server/flashmat-server" --port "$port" --db "$tmp/bench.db" --workers "$WORKERS" \
  2> "$tmp/server.log" &
pids+=($!)
for _ in $(seq 300); do curl -fs "$url/readyz" > /dev/null && break; sleep 0.2; done
done_jobs() {
  curl -fs "$url/metrics" | awk '/^flashmat_jobs_total\{outcome="done"\}/ {print $2}' | head -1
}
"$build/client/flashmat" --url "$url" upload "$photo" --wait > /dev/null  # warm-up

measure() {  # $1: extra uploaders (0 or more); prints captures per minute
  local load=()
  timeout $((PHASE_S + 30)) "$build/client/flashmat" --url "$url" loadtest --concurrency "$E2E" \
    --duration $((PHASE_S + 10)) --photo "$photo" --unique --routes capture > /dev/null 2>&1 &
  load+=($!)
  if [ "$1" -gt 0 ]; then
    timeout $((PHASE_S + 30)) nice -n "$FLOOD_NICE" "$build/client/flashmat" --url "$url" loadtest --concurrency "$1" \
      --duration $((PHASE_S + 10)) --photo "$photo" --unique --routes upload > "$tmp/flood.txt" 2>&1 &
    load+=($!)
  fi
  sleep 5  # the queue fills
  local a b
  a=$(done_jobs)
  sleep "$PHASE_S"
  b=$(done_jobs)
  for p in "${load[@]}"; do kill "$p" 2> /dev/null || true; done
  wait "${load[@]}" 2> /dev/null || true
  python3 -c "print(f'{($b - $a) * 60 / $PHASE_S:.1f}')"
}
idle=$(measure 0)
sleep 20  # the queue drains
flood=$(measure "$UPLOADERS")
echo "overload, $(date +%F): $WORKERS workers, $E2E end-to-end clients, ${PHASE_S} s per phase"
echo "idle: $idle captures/min; with $UPLOADERS uploaders: $flood captures/min;" \
  "ratio $(python3 -c "print(f'{$flood / $idle:.2f}' if $idle else 'n/a')")"
grep -E "^POST" "$tmp/flood.txt" || true
