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

work=$(mktemp -d "${TMPDIR:-/tmp}/flashmat-scaleout-XXXXXX")
chmod 755 "$work"
pids=()
as_pg=()
if [ "$(id -u)" -eq 0 ]; then as_pg=(runuser -u postgres --); fi
cleanup() {
  local status=$?
  trap - EXIT INT TERM
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2> /dev/null || true; done
  sleep 1
  for pid in "${pids[@]}"; do kill -KILL "$pid" 2> /dev/null || true; done
  if [ -d "$work/pg" ]; then
    (cd "$work" && "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$work/pg" -m immediate stop > /dev/null 2>&1) || true
  fi
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
fail() { echo "scaleout_bench: $*" >&2; exit 1; }
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

# PostgreSQL: a throwaway cluster, trust authentication on loopback only. Durable commits
# (fsync on), as a real deployment would run.
pg_port=$(free_port)
mkdir "$work/pg"
if [ ${#as_pg[@]} -gt 0 ]; then chown postgres "$work/pg"; fi
(cd "$work" && timeout 120 "${as_pg[@]}" "$pg_bin/initdb" -D "$work/pg" -U flashmat --auth=trust \
  -E UTF8 > "$work/initdb.log" 2>&1) || fail "initdb failed: $(cat "$work/initdb.log")"
cat >> "$work/pg/postgresql.conf" << EOF
listen_addresses = '127.0.0.1'
port = $pg_port
unix_socket_directories = '$work/pg'
max_connections = 200
EOF
(cd "$work" && timeout 60 "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$work/pg" -l "$work/pg/log" -w start \
  > /dev/null) || fail "PostgreSQL did not start: $(cat "$work/pg/log")"
pg_url() { echo "postgresql://flashmat@127.0.0.1:$pg_port/$1"; }
psql -X -q "$(pg_url postgres)" -c "CREATE DATABASE e2e" -c "CREATE DATABASE e2e2" -c "CREATE DATABASE reads"

bounded() { local limit=$1; shift; timeout "$limit" "$@"; }
bounded 120 "$synth_bin" --count 1 --seed 7 --photos --quiet --size "$PHOTO_SIZE" \
  --out "$work/photo" > /dev/null
photos=("$work"/photo/*.jpg)
photo=${photos[0]}
model_args=(--allow-untrained)
[ -f "$root/models/default.safetensors" ] && model_args=(--model "$root/models/default.safetensors")

# start_server NAME DB WORKERS [ARGS...]: sets $port once it answers. (Not in a $(...): the
# server would hold the substitution's pipe open, and its pid would be lost with the subshell.)
start_server() {
  local name=$1 db=$2 workers=$3
  shift 3
  "$server_bin" --host 127.0.0.1 --port 0 --port-file "$work/$name.port" --db "$db" \
    --engine torch "${model_args[@]}" --workers "$workers" --threads 1 --queue 100000 \
    --drain-timeout 2000 "$@" > /dev/null 2> "$work/$name.log" &
  pids+=($!)
  for _ in $(seq 1 600); do
    if [ -s "$work/$name.port" ] && curl -fs --max-time 5 \
      "http://127.0.0.1:$(cat "$work/$name.port")/healthz" > /dev/null; then
      port=$(cat "$work/$name.port")
      return 0
    fi
    sleep 0.1
  done
  fail "server $name did not start: $(tail -n 5 "$work/$name.log")"
}
stop_servers() {
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2> /dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2> /dev/null || true; done
  pids=()
}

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
# start_nginx NAME PORTS...: the shipped config, rate limits and TLS off, upstream PORTS;
# sets $port.
start_nginx() {
  local name=$1
  shift
  local upstream="" conf="$work/$name-site.conf"
  port=$(free_port)
  for p in "$@"; do upstream+="    server 127.0.0.1:$p;\n"; done
  sed -e '/limit_req/d' -e '/ssl_/d' -e "s|listen 80;|listen 127.0.0.1:$(free_port);|" \
    -e "s|listen 443 ssl http2;|listen 127.0.0.1:$port;|" \
    -e "s|    server 127.0.0.1:8080;|$upstream|" \
    "$root/deploy/nginx/flashmat.conf" > "$conf"
  mkdir -p "$work/$name-tmp"
  cat > "$work/$name-nginx.conf" << EOF
$( [ "$(id -u)" -eq 0 ] && echo "user root;" )
worker_processes 1;
daemon off;
pid $work/$name-nginx.pid;
events { worker_connections 1024; }
http {
  access_log off;
  client_body_temp_path $work/$name-tmp/body;
  proxy_temp_path $work/$name-tmp/proxy;
  fastcgi_temp_path $work/$name-tmp/fastcgi;
  uwsgi_temp_path $work/$name-tmp/uwsgi;
  scgi_temp_path $work/$name-tmp/scgi;
  include $conf;
}
EOF
  /usr/sbin/nginx -t -e "$work/$name-nginx.err" -c "$work/$name-nginx.conf" > /dev/null 2>&1 ||
    fail "nginx -t: $(/usr/sbin/nginx -t -e "$work/$name-nginx.err" -c "$work/$name-nginx.conf" 2>&1)"
  /usr/sbin/nginx -e "$work/$name-nginx.err" -c "$work/$name-nginx.conf" > /dev/null 2>&1 &
  pids+=($!)
  for _ in $(seq 1 100); do
    curl -fs --max-time 2 "http://127.0.0.1:$port/healthz" > /dev/null && return 0
    sleep 0.1
  done
  fail "nginx did not start: $(cat "$work/$name-nginx.err")"
}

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
