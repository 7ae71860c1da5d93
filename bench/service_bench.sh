#!/usr/bin/env bash
# The capture service under load, for docs/benchmarks.md. Starts flashmat-server on 127.0.0.1
# (a free port, a temporary SQLite database, the torch engine, 2 workers) and measures it with
# the project's own `flashmat loadtest`, in bounded phases run in the order c, b, a:
#   c) end to end: clients that upload a new photo and poll it until done; captures per minute
#   b) status and map GETs of a done capture while inference runs (WORKERS end-to-end clients
#      in the background keep every worker busy): requests per second and latency
#   a) upload acceptance: UPLOADERS concurrent uploaders of new photos (each a new capture,
#      queued, not a duplicate); 202 latency p50/p99. The queue is made large enough that
#      uploads measure acceptance, not 503s. Last, because they leave a backlog of captures
#   d) the server's peak resident memory (VmHWM) right after a, its backlog still running
# The test photo comes from flashmat-synth (a synthetic flash photo, PHOTO_SIZE pixels square).
# The real default model (models/default.safetensors) is used when present, otherwise an
# untrained network (--allow-untrained); the output names the one that ran.
#
# Builds nothing: BUILD must hold server/flashmat-server, client/flashmat, core/flashmat-synth.
# Loopback only. The server, background clients and the temporary folder are cleaned up on
# exit, on failure and on Ctrl-C. Prints a Markdown table with the machine, date and command.
#
# usage: bench/service_bench.sh [BUILD]                 BUILD defaults to build (repo root)
# environment (defaults): PHASE_S=20 seconds per phase, UPLOADERS=32, READERS=8 (phase b),
#   E2E=4 end-to-end clients (phase c), WORKERS=2, HTTP_THREADS=64 (the server's default),
#   PHOTO_SIZE=1024, UPLOAD_RATE=20 (phase a2: open-loop uploads per second over the same
#   uploaders), RAW=0 (1: also print every loadtest report)
# Takes about 3 x PHASE_S plus model load and one warm-up capture; every step has a timeout.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$root/build}" && pwd)
PHASE_S=${PHASE_S:-20}
UPLOADERS=${UPLOADERS:-32}
READERS=${READERS:-8}
E2E=${E2E:-4}
WORKERS=${WORKERS:-2}
HTTP_THREADS=${HTTP_THREADS:-64}
PHOTO_SIZE=${PHOTO_SIZE:-1024}
UPLOAD_RATE=${UPLOAD_RATE:-20}
RAW=${RAW:-0}
command_line="PHASE_S=$PHASE_S UPLOADERS=$UPLOADERS READERS=$READERS E2E=$E2E WORKERS=$WORKERS"
command_line+=" HTTP_THREADS=$HTTP_THREADS PHOTO_SIZE=$PHOTO_SIZE UPLOAD_RATE=$UPLOAD_RATE"
command_line+=" bench/service_bench.sh ${1:-build}"

server_bin=$build/server/flashmat-server
client_bin=$build/client/flashmat
synth_bin=$build/core/flashmat-synth
for b in "$server_bin" "$client_bin" "$synth_bin"; do
  [ -x "$b" ] || { echo "service_bench: $b is missing; build it first" >&2; exit 2; }
done

work=$(mktemp -d "${TMPDIR:-/tmp}/flashmat-service-bench-XXXXXX")
server_pid=""
child_pid=""       # the step running now (see bounded)
background_pid=""  # the captures that keep the workers busy in phase b
# Stops what this script started (by pid) and removes the temporary folder; runs on any exit.
cleanup() {
  local status=$?
  trap - EXIT INT TERM
  for pid in $child_pid $background_pid; do kill "$pid" 2> /dev/null || true; done
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2> /dev/null; then
    kill -TERM "$server_pid" 2> /dev/null || true
    for _ in $(seq 1 100); do  # up to 10 s, then kill -9
      kill -0 "$server_pid" 2> /dev/null || break
      sleep 0.1
    done
    kill -KILL "$server_pid" 2> /dev/null || true
    wait "$server_pid" 2> /dev/null || true
  fi
  if [ "$status" -eq 130 ]; then
    echo "service_bench: interrupted; cleaned up" >&2
  elif [ "$status" -ne 0 ] && [ -s "$work/server.log" ]; then
    echo "service_bench: failed; the server's last log lines, requests left out:" >&2
    grep -v '"event":"request"' "$work/server.log" | tail -n 20 >&2 || true
  fi
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

fail() { echo "service_bench: $*" >&2; exit 1; }

# Runs "$@" for at most LIMIT seconds. In the background and waited for, so that a signal to
# this script runs the cleanup at once (bash runs traps only between foreground commands, and
# timeout keeps its command out of the terminal's Ctrl-C).
bounded() {
  local limit=$1 rc=0
  shift
  timeout "$limit" "$@" &
  child_pid=$!
  wait "$child_pid" || rc=$?
  child_pid=""
  return "$rc"
}

# The test photo.
bounded 120 "$synth_bin" --count 1 --seed 7 --photos --quiet --size "$PHOTO_SIZE" \
  --out "$work/photo" > /dev/null
photos=("$work"/photo/*.jpg)
photo=${photos[0]}

# The server.
model_args=(--allow-untrained)
if [ -f "$root/models/default.safetensors" ]; then
  model_args=(--model "$root/models/default.safetensors")
fi
load_before=$(cut -d ' ' -f 1-3 /proc/loadavg)
"$server_bin" --host 127.0.0.1 --port 0 --port-file "$work/port" --db "$work/captures.db" \
  --engine torch "${model_args[@]}" --workers "$WORKERS" --http-threads "$HTTP_THREADS" \
  --queue 100000 --drain-timeout 2000 2> "$work/server.log" &
server_pid=$!
for _ in $(seq 1 600); do  # the model loads in seconds; give up after 60 s
  [ -s "$work/port" ] && curl -fs --max-time 5 "http://127.0.0.1:$(cat "$work/port")/readyz" > "$work/ready.json" &&
    break
  kill -0 "$server_pid" 2> /dev/null || fail "the server exited while starting"
  sleep 0.1
done
url="http://127.0.0.1:$(cat "$work/port")"
curl -fs --max-time 5 "$url/readyz" > "$work/ready.json" || fail "the server was not ready after 60 s"
model=$(sed -n 's/.*"model":"\([^"]*\)".*/\1/p' "$work/ready.json")
trained=$(sed -n 's/.*"model_trained":\([a-z]*\).*/\1/p' "$work/ready.json")
export FLASHMAT_URL=$url

# Runs `flashmat loadtest` for one phase, bounded, its report into $work/NAME.txt.
loadtest() {
  local name=$1
  shift
  bounded $((PHASE_S + 120)) "$client_bin" loadtest --duration "$PHASE_S" "$@" \
    > "$work/$name.txt" || fail "loadtest $name failed: $(cat "$work/$name.txt")"
}
# ROUTE's row of a loadtest report: count errors p50 p95 p99 max statuses... ("" if absent).
row() { awk -v r="$2" 'substr($0, 1, length(r) + 1) == r " " { print substr($0, 43) }' "$1"; }
field() { row "$1" "$2" | awk -v n="$3" '{ print $n }'; }
elapsed() { awk 'NR == 1 { print $4 }' "$1"; }
per_s() { awk -v c="$1" -v s="$2" 'BEGIN { if (s > 0) printf "%.1f", c / s; else print "-" }'; }
statuses() { row "$1" "$2" | awk '{ for (i = 7; i <= NF; ++i) printf "%s%s", $i, (i < NF ? " " : "") }'; }

# Warm-up, and the done capture that phase b reads.
bounded 600 "$client_bin" upload "$photo" --wait --wait-timeout 540 > "$work/warmup.txt" ||
  fail "the warm-up capture failed: $(cat "$work/warmup.txt")"
capture_id=$(grep -o 'cap_[a-z2-7]\{26\}' "$work/warmup.txt" | head -n 1)
grep -q "  done" "$work/warmup.txt" || fail "the warm-up capture did not finish: $(cat "$work/warmup.txt")"

# c) end to end.
loadtest e2e --routes capture --photo "$photo" --concurrency "$E2E"

# b) reads while every worker is busy.
timeout $((PHASE_S + 120)) "$client_bin" loadtest --duration $((PHASE_S + 2)) --routes capture \
  --photo "$photo" --concurrency "$WORKERS" > "$work/busy.txt" &
background_pid=$!
sleep 1  # let the background captures reach the workers
loadtest reads --routes status,map --capture "$capture_id" --concurrency "$READERS"
wait "$background_pid" || fail "the background captures failed: $(cat "$work/busy.txt")"
background_pid=""

# a) uploads; d) memory right after them, with their backlog still running.
loadtest uploads --routes upload --unique --photo "$photo" --concurrency "$UPLOADERS"
# a2) the same uploaders at a fixed offered rate: latency without closed-loop queueing.
loadtest uploads_rate --routes upload --unique --photo "$photo" --concurrency "$UPLOADERS" \
  --rate "$UPLOAD_RATE"
hwm_kb=$(awk '/^VmHWM:/ { print $2 }' "/proc/$server_pid/status")
rss_kb=$(awk '/^VmRSS:/ { print $2 }' "/proc/$server_pid/status")
curl -fs --max-time 5 "$url/readyz" > "$work/after.json" || true  # 503 once the backlog fills the queue
backlog=$(sed -n 's/.*"queue_depth":\([0-9]*\).*/\1/p' "$work/after.json")

up="POST /v1/captures"
status_route="GET /v1/captures/{id}"
map_route="GET /v1/captures/{id}/maps/{map}.png"
e2e_route="capture end-to-end"
e2e_line=$(grep '^captures:' "$work/e2e.txt" || true)  # "captures: N done, X per minute; U ..."
cpm=$(sed -n 's/.* done, \([0-9.]*\) per minute.*/\1/p' <<< "$e2e_line")
e2e_done=$(sed -n 's/^captures: \([0-9]*\) done.*/\1/p' <<< "$e2e_line")
e2e_unfinished=$(sed -n 's/.*; \([0-9]*\) unfinished.*/\1/p' <<< "$e2e_line")
mib() { awk -v k="$1" 'BEGIN { printf "%.0f", k / 1024 }'; }
# Requests per second of ROUTE in report NAME.
rate() { per_s "$(field "$work/$1.txt" "$2" 1)" "$(elapsed "$work/$1.txt")"; }
# | PHASE | CLIENTS | RESULT | then p50, p99, errors and statuses of ROUTE in report NAME.
table_row() {
  local file=$work/$4.txt route=$5
  echo "| $1 | $2 | $3 | $(field "$file" "$route" 3) | $(field "$file" "$route" 5) |" \
    "$(field "$file" "$route" 2) | $(statuses "$file" "$route") |"
}

cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -n 1)
mem=$(awk '/^MemTotal:/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)
echo "## Capture service ($(date -u +%Y-%m-%dT%H:%M:%SZ))"
echo
echo "- command: \`$command_line\`"
echo "- machine: $(nproc) CPUs ($cpu), $mem; load average before the run: $load_before"
echo "- server: flashmat-server --engine torch, $WORKERS workers, $HTTP_THREADS HTTP threads, model"
echo "  $model (trained: ${trained:-?})"
echo "- photo: flashmat-synth ${PHOTO_SIZE}x${PHOTO_SIZE} JPEG, $(wc -c < "$photo") bytes; $PHASE_S s per phase"
echo
echo "| phase | clients | result | p50 ms | p99 ms | errors | statuses |"
echo "|---|---|---|---|---|---|---|"
table_row "a) upload acceptance (new captures)" "$UPLOADERS" "$(rate uploads "$up") uploads/s" \
  uploads "$up"
table_row "a2) upload acceptance at $UPLOAD_RATE/s offered" "$UPLOADERS" \
  "$(rate uploads_rate "$up") uploads/s" uploads_rate "$up"
table_row "b) status GET while inference runs" "$READERS" "$(rate reads "$status_route") req/s" \
  reads "$status_route"
table_row "b) map PNG GET while inference runs" "(same)" "$(rate reads "$map_route") req/s" \
  reads "$map_route"
table_row "c) end to end (upload until done)" "$E2E" \
  "${cpm:-0} captures/min (${e2e_done:-0} done, ${e2e_unfinished:-0} unfinished)" e2e "$e2e_route"
echo "| d) server memory after a, a2, b, c | | VmHWM $(mib "$hwm_kb") MiB (VmRSS $(mib "$rss_kb") MiB," \
  "${backlog:-?} captures still queued) | | | | |"
echo
echo "End-to-end times include up to 100 ms of polling; p50/p99 are nearest-rank over the phase."
if [ "$RAW" = 1 ]; then
  for name in e2e busy reads uploads uploads_rate; do
    # shellcheck disable=SC2016  # the backticks are Markdown, not a command
    printf '\n```\n# %s\n%s\n```\n' "$name" "$(cat "$work/$name.txt")"
  done
fi
