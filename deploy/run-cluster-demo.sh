#!/usr/bin/env bash
# The scale-out worked example on one machine (docs/scaling.md): one PostgreSQL, two
# flashmat-server processes sharing it, nginx in front with deploy/nginx/flashmat.conf. It
# uploads four procedural flash photos through nginx, kills one server with SIGKILL while
# it holds captures, shows the other finish them, and downloads the maps through nginx.
# Everything runs on 127.0.0.1 from a temporary folder and is stopped on exit.
#   nginx :PORT  ->  server a (--role all)  \
#                ->  server b (--role all)   }-> PostgreSQL (a throwaway cluster)
# Needs a build (deploy/run-demo.sh makes one) and the packages of deploy/install-deps.sh.
# nginx runs its config with the rate limits and TLS taken out (one client address; the CLI
# speaks plain HTTP). Output: out/cluster-demo/CAPTURE_ID/ (maps, previews, capture.json).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
out=${FLASHMAT_DEMO_OUT:-$root/out/cluster-demo}
server_bin=$build/server/flashmat-server
client_bin=$build/client/flashmat
pg_bin=${FLASHMAT_PG_BIN:-/usr/lib/postgresql/15/bin}
for b in "$server_bin" "$client_bin" "$build/core/flashmat-synth" "$pg_bin/pg_ctl" /usr/sbin/nginx; do
  [ -x "$b" ] || { echo "run-cluster-demo: $b is missing: run deploy/run-demo.sh first" >&2; exit 2; }
done
model_args=(--allow-untrained)
[ -f "$root/models/default.safetensors" ] && model_args=(--model "$root/models/default.safetensors")
# Short leases so that the demo's takeover happens in seconds (the default is 30 s).
server_args=(--engine torch "${model_args[@]}" --threads 1 --lease-ms 3000)
tool_name=run-cluster-demo
# shellcheck source=cluster-lib.sh
source "$root/deploy/cluster-lib.sh"

echo "== PostgreSQL: a throwaway cluster in $work/pg"
pg_start
pg_create flashmat
db=$(pg_url flashmat)
echo "== two servers on $db"
start_server a "$db" 1; a_port=$port
start_server b "$db" 1; b_port=$port
echo "   a on 127.0.0.1:$a_port, b on 127.0.0.1:$b_port"
start_nginx front "$a_port" "$b_port"
front="http://127.0.0.1:$port"
echo "== nginx on $front, round robin over both"

"$build/core/flashmat-synth" --count 4 --seed 11 --photos --quiet --out "$work/photos" > /dev/null
ids=()
for photo in "$work"/photos/*.jpg; do
  id=$("$client_bin" --url "$front" upload "$photo" --fov 50 | grep -o 'cap_[a-z2-7]\{26\}' | head -n 1)
  ids+=("$id")
  echo "   uploaded $(basename "$photo") -> $id"
done

echo "== kill -9 server b once it has finished its first capture (it holds the next)"
for _ in $(seq 1 600); do
  grep -q '"event":"capture_done"' "$work/b.log" 2> /dev/null && break
  sleep 0.05
done
kill -KILL "${pids[1]}"
wait "${pids[1]}" 2> /dev/null || true
echo "   b killed; its captures go back to the queue when their leases lapse (3 s)"

for id in "${ids[@]}"; do
  timeout 120 "$client_bin" --url "$front" status "$id" --wait > /dev/null ||
    fail "capture $id did not finish: $(tail -n 3 "$work/a.log")"
done
echo "== every capture done; by server a: $(grep -c '"event":"capture_done"' "$work/a.log"), by b before it died: $(grep -c '"event":"capture_done"' "$work/b.log" || true)"

rm -rf "$out" && mkdir -p "$out"
for id in "${ids[@]}"; do
  "$client_bin" --url "$front" download "$id" -o "$out/$id" > /dev/null
  attempts=$(sed -n 's/.*"attempts": *\([0-9]*\).*/\1/p' "$out/$id/capture.json" | head -n 1)
  echo "   $out/$id (started $attempts time(s)): $(ls "$out/$id" | tr '\n' ' ')"
done
