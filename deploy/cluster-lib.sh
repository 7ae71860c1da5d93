# Shared by bench/scaleout_bench.sh and deploy/run-cluster-demo.sh: a throwaway cluster on
# 127.0.0.1 (PostgreSQL, flashmat-server processes, nginx with deploy/nginx/flashmat.conf),
# everything in one temporary folder ($work), stopped and removed on exit (EXIT/INT/TERM
# traps). Source it after setting tool_name (for messages), root (the repository),
# server_bin, pg_bin (PostgreSQL's binaries) and server_args. Loopback only; every wait is
# bounded.
# shellcheck shell=bash

work=$(mktemp -d "${TMPDIR:-/tmp}/flashmat-$tool_name-XXXXXX")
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
fail() { echo "$tool_name: $*" >&2; exit 1; }
free_port() { python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

# pg_start: a throwaway PostgreSQL cluster, trust authentication on loopback only, durable
# commits (fsync on) as a real deployment would run; sets pg_port. As root, PostgreSQL runs as
# the `postgres` user (it refuses root).
pg_start() {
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
}
pg_url() { echo "postgresql://flashmat@127.0.0.1:$pg_port/$1"; }  # database $1
pg_create() { psql -X -q "$(pg_url postgres)" -c "CREATE DATABASE $1" > /dev/null; }

# start_server NAME DB WORKERS [ARGS...]: flashmat-server on a free loopback port with
# "${server_args[@]}" (set by the caller: engine, model, ...) and ARGS; sets $port once it
# answers. (Not in a $(...): the server would hold the substitution's pipe open, and its pid
# would be lost with the subshell.) Its log: $work/NAME.log.
start_server() {
  local name=$1 db=$2 workers=$3
  shift 3
  "$server_bin" --host 127.0.0.1 --port 0 --port-file "$work/$name.port" --db "$db" \
    --workers "$workers" "${server_args[@]}" "$@" > /dev/null 2> "$work/$name.log" &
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
