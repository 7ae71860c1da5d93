#!/usr/bin/env bash
# Scale-out on PostgreSQL, for docs/benchmarks.md: captures per minute and GET throughput with
# one and two flashmat-server processes on one PostgreSQL, beside the SQLite baseline measured
# in the same run. Starts everything itself on 127.0.0.1: a throwaway PostgreSQL cluster (in a
# temporary folder; as the `postgres` user when run as root), the servers (torch engine, the
# shipped model), and for the GET phases nginx with deploy/nginx/flashmat.conf in front.
#
# Phases, PHASE_S seconds each, measured with `flashmat loadtest`:
#   e2e  clients upload new photos and poll each until done: captures per minute
#        sqlite     1 process, WORKERS workers
#        pg-1       1 process, WORKERS workers, on PostgreSQL
#        pg-2       2 processes, WORKERS / 2 workers each, uploads through the first
#   get  status and map GETs of one done capture through nginx: requests per second
#        sqlite     nginx -> 1 server
#        pg-2       nginx -> 2 servers (round robin), one database
# nginx runs the shipped config with two changes a benchmark needs: the per-client rate
# limits are removed (every request comes from 127.0.0.1) and TLS is off (the CLI speaks plain
# HTTP); the upstream block lists the servers.
#
# usage: bench/scaleout_bench.sh [BUILD]              BUILD defaults to build (repo root)
# environment (defaults): PHASE_S=20, WORKERS=2, E2E=4 end-to-end clients, READERS=8,
#   PHOTO_SIZE=1024
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
PHASE_S=${PHASE_S:-20}
WORKERS=${WORKERS:-2}
E2E=${E2E:-4}
READERS=${READERS:-8}
PHOTO_SIZE=${PHOTO_SIZE:-1024}
command_line="PHASE_S=$PHASE_S WORKERS=$WORKERS E2E=$E2E READERS=$READERS PHOTO_SIZE=$PHOTO_SIZE"
command_line+=" bench/scaleout_bench.sh ${1:-build}"

server_bin=$build/server/flashmat-server
client_bin=$build/client/flashmat
synth_bin=$build/core/flashmat-synth
pg_bin=${FLASHMAT_PG_BIN:-/usr/lib/postgresql/15/bin}
for b in "$server_bin" "$client_bin" "$synth_bin" "$pg_bin/pg_ctl" /usr/sbin/nginx; do
  [ -x "$b" ] || { echo "scaleout_bench: $b is missing (build, or deploy/install-deps.sh)" >&2; exit 2; }
done

tool_name=scaleout_bench
server_args=()  # set below, once the model is known
# shellcheck source=../deploy/cluster-lib.sh
source "$root/deploy/cluster-lib.sh"
pg_start
for db in e2e e2e2 reads; do pg_create "$db"; done

bounded() { local limit=$1; shift; timeout "$limit" "$@"; }
bounded 120 "$synth_bin" --count 1 --seed 7 --photos --quiet --size "$PHOTO_SIZE" \
  --out "$work/photo" > /dev/null
photos=("$work"/photo/*.jpg)
photo=${photos[0]}
model_args=(--allow-untrained)
[ -f "$root/models/default.safetensors" ] && model_args=(--model "$root/models/default.safetensors")
server_args=(--engine torch "${model_args[@]}" --threads 1 --queue 100000 --drain-timeout 2000)

# loadtest NAME PORT ARGS...: one bounded phase, report in $work/NAME.txt.
loadtest() {
  local name=$1 port=$2
  shift 2
  bounded $((PHASE_S + 120)) "$client_bin" --url "http://127.0.0.1:$port" loadtest \
    --duration "$PHASE_S" "$@" > "$work/$name.txt" || fail "loadtest $name: $(cat "$work/$name.txt")"
}
warm_up() {  # one capture, done: the id
  bounded 600 "$client_bin" --url "http://127.0.0.1:$1" upload "$photo" --wait \
    --wait-timeout 540 > "$work/warm-$1.txt" || fail "warm-up failed: $(cat "$work/warm-$1.txt")"
  grep -o 'cap_[a-z2-7]\{26\}' "$work/warm-$1.txt" | head -n 1
}
cpm() { sed -n 's/^captures: [0-9]* done, \([0-9.]*\) per minute.*/\1/p' "$work/$1.txt"; }
row() { awk -v r="$2" 'substr($0, 1, length(r) + 1) == r " " { print substr($0, 43) }' "$work/$1.txt"; }
rps() {  # requests per second over both GET routes of report NAME, and their errors
  local n=0 e=0 s
  s=$(awk 'NR == 1 { print $4 }' "$work/$1.txt")
  for r in "GET /v1/captures/{id}" "GET /v1/captures/{id}/maps/{map}.png"; do
    n=$((n + $(row "$1" "$r" | awk '{ print $1 }')))
    e=$((e + $(row "$1" "$r" | awk '{ print $2 }')))
  done
  awk -v n="$n" -v s="$s" -v e="$e" 'BEGIN { printf "%.0f req/s (%d errors)", n / s, e }'
}

# ---- End to end ------------------------------------------------------------------------------
half=$((WORKERS / 2 > 0 ? WORKERS / 2 : 1))
start_server sqlite "$work/e2e.db" "$WORKERS"; p=$port
warm_up "$p" > /dev/null
loadtest e2e-sqlite "$p" --routes capture --photo "$photo" --concurrency "$E2E"
stop_servers

start_server pg1 "$(pg_url e2e)" "$WORKERS"; p=$port
warm_up "$p" > /dev/null
loadtest e2e-pg1 "$p" --routes capture --photo "$photo" --concurrency "$E2E"
stop_servers

start_server pg2a "$(pg_url e2e2)" "$half"; p=$port
start_server pg2b "$(pg_url e2e2)" "$half"; q=$port
warm_up "$p" > /dev/null
warm_up "$q" > /dev/null
loadtest e2e-pg2 "$p" --routes capture --photo "$photo" --concurrency "$E2E"
done_a=$(grep -c '"capture_done"' "$work/pg2a.log" || true)
done_b=$(grep -c '"capture_done"' "$work/pg2b.log" || true)
stop_servers

# ---- GETs through nginx ----------------------------------------------------------------------
start_server get-sqlite "$work/reads.db" 1; p=$port
id=$(warm_up "$p")
start_nginx sqlite "$p"; n=$port
loadtest get-sqlite "$n" --routes status,map --capture "$id" --concurrency "$READERS"
stop_servers

start_server get-pga "$(pg_url reads)" 1; p=$port
start_server get-pgb "$(pg_url reads)" 1; q=$port
id=$(warm_up "$p")
start_nginx pg2 "$p" "$q"; n=$port
loadtest get-pg2 "$n" --routes status,map --capture "$id" --concurrency "$READERS"
served_a=$(grep -c '"event":"request"' "$work/get-pga.log" || true)
served_b=$(grep -c '"event":"request"' "$work/get-pgb.log" || true)
stop_servers

cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
echo "## Scale-out on PostgreSQL ($(date -u +%Y-%m-%dT%H:%M:%SZ))"
echo
echo "- command: \`$command_line\`"
echo "- machine: $(nproc) CPUs ($cpu); PostgreSQL $("$pg_bin/postgres" --version | awk '{ print $3 }') on the same machine, fsync on"
echo "- photo: flashmat-synth ${PHOTO_SIZE}x${PHOTO_SIZE} JPEG; $PHASE_S s per phase; torch engine, 1 thread per worker"
echo
echo "| phase | store | processes x workers | result |"
echo "|---|---|---|---|"
echo "| end to end, $E2E clients | SQLite | 1 x $WORKERS | $(cpm e2e-sqlite) captures/min |"
echo "| end to end, $E2E clients | PostgreSQL | 1 x $WORKERS | $(cpm e2e-pg1) captures/min |"
echo "| end to end, $E2E clients | PostgreSQL | 2 x $half | $(cpm e2e-pg2) captures/min (done by each: $done_a, $done_b, warm-ups included) |"
echo "| GETs through nginx, $READERS clients | SQLite | 1 server | $(rps get-sqlite) |"
echo "| GETs through nginx, $READERS clients | PostgreSQL | 2 servers | $(rps get-pg2) (requests logged by each: $served_a, $served_b) |"
