#!/usr/bin/env bash
# Soak: flashmat-server under a steady mixed load for a long time, its memory sampled
# throughout, for docs/benchmarks.md (issue 18). Starts the server on 127.0.0.1 (a free port, a
# temporary database, ENGINE), then for DURATION_S runs `flashmat loadtest` with every route
# (health, list, status, map, upload of new photos, end-to-end captures) at RATE requests/s,
# and samples the server's VmRSS, VmHWM, open descriptors and the database size every
# SAMPLE_S seconds into OUT/soak.csv. Prints the loadtest report and a summary: memory at the
# first sample after warm-up, at the end, and the largest; growth per 10 minutes from a
# least-squares line over the second half (a leak shows as steady growth, not as a plateau).
#
# usage: bench/soak.sh [BUILD]        BUILD defaults to build
# environment (defaults): DURATION_S=1800, RATE=20, CONCURRENCY=8, SAMPLE_S=10, ENGINE=fake
#   (torch: the shipped model; slower, realistic), OUT=out/soak
# Loopback only; the server, the load and the temporary folder are cleaned up on exit.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
DURATION_S=${DURATION_S:-1800}
RATE=${RATE:-20}
CONCURRENCY=${CONCURRENCY:-8}
SAMPLE_S=${SAMPLE_S:-10}
ENGINE=${ENGINE:-fake}
OUT=${OUT:-$root/out/soak}
mkdir -p "$OUT"
tmp=$(mktemp -d)
server_pid=""
load_pid=""
cleanup() {
  [ -n "$load_pid" ] && kill "$load_pid" 2> /dev/null || true
  [ -n "$server_pid" ] && kill "$server_pid" 2> /dev/null && wait "$server_pid" 2> /dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT INT TERM

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
url=http://127.0.0.1:$port
"$build/core/flashmat-synth" --count 1 --seed 7 --photos --quiet --out "$tmp/photo" > /dev/null
photo=$(ls "$tmp"/photo/*.jpg | head -1)
extra=()
[ "$ENGINE" = fake ] && extra=(--engine fake)
"$build/server/flashmat-server" "${extra[@]}" --port "$port" --db "$tmp/soak.db" \
  2> "$tmp/server.log" &
server_pid=$!
for _ in $(seq 100); do curl -fs "$url/healthz" > /dev/null && break; sleep 0.2; done
id=$("$build/client/flashmat" --url "$url" upload "$photo" --wait 2> /dev/null | awk '{print $2}' | head -1)

timeout $((DURATION_S + 60)) "$build/client/flashmat" --url "$url" loadtest \
  --concurrency "$CONCURRENCY" --duration "$DURATION_S" --rate "$RATE" --photo "$photo" --unique \
  --capture "$id" --routes health,list,status,map,upload,capture > "$OUT/loadtest.txt" 2>&1 &
load_pid=$!

echo "seconds,rss_kb,hwm_kb,fds,db_bytes" > "$OUT/soak.csv"
start=$(date +%s)
while kill -0 "$load_pid" 2> /dev/null; do
  now=$(( $(date +%s) - start ))
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$server_pid/status")
  hwm=$(awk '/VmHWM/ {print $2}' "/proc/$server_pid/status")
  fds=$(ls "/proc/$server_pid/fd" | wc -l)
  db=$(du -cb "$tmp"/soak.db* | tail -1 | cut -f1)
  echo "$now,$rss,$hwm,$fds,$db" >> "$OUT/soak.csv"
  sleep "$SAMPLE_S"
done
wait "$load_pid" || true
load_pid=""
cat "$OUT/loadtest.txt"
python3 - "$OUT/soak.csv" "$DURATION_S" "$RATE" "$ENGINE" << 'PY'
import csv, sys, time
rows = [r for r in csv.DictReader(open(sys.argv[1]))]
t = [float(r["seconds"]) for r in rows]
rss = [float(r["rss_kb"]) / 1024 for r in rows]
warm = next((i for i, s in enumerate(t) if s >= 60), 0)
half = rows[len(rows) // 2:]
ht = [float(r["seconds"]) for r in half]
hr = [float(r["rss_kb"]) / 1024 for r in half]
n = len(ht)
mt, mr = sum(ht) / n, sum(hr) / n
var = sum((x - mt) ** 2 for x in ht) or 1.0
slope = sum((x - mt) * (y - mr) for x, y in zip(ht, hr)) / var
print(f"\nsoak {sys.argv[2]} s at {sys.argv[3]} req/s, engine {sys.argv[4]}, {time.strftime('%Y-%m-%d')}")
print(f"RSS after warm-up {rss[warm]:.0f} MiB, at the end {rss[-1]:.0f} MiB, largest {max(rss):.0f} MiB; "
      f"second-half trend {slope * 600:+.1f} MiB per 10 min; descriptors at the end "
      f"{rows[-1]['fds']}; database {int(rows[-1]['db_bytes']) / 1e6:.0f} MB")
PY
