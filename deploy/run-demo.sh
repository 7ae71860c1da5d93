#!/usr/bin/env bash
# The main job, from a fresh Debian 12 checkout: install dependencies, build, make a sample
# flash photo with the project's own material generator, capture it offline (in-process), then
# through the service: start flashmat-server on 127.0.0.1, upload with the flashmat client,
# wait, download the maps and the preview renders, stop the server.
# Output: out/demo/
#   sample/    the generated photo (NNNNNN-class.jpg) and its ground truth (dataset PNG)
#   offline/   `flashmat capture`: normal/diffuse/roughness/specular.png, input.png, capture.json
#   server/    the same through the server, plus render-{flash,raking,top}.png
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
out=${FLASHMAT_DEMO_OUT:-$root/out/demo}

bash "$root/deploy/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" -j "$(nproc)" --target flashmat-synth flashmat-server flashmat flashmat-capture

rm -rf "$out" && mkdir -p "$out"
"$build/core/flashmat-synth" --count 1 --seed 7 --classes leather --photos --quiet --out "$out/sample"
photo=$(ls "$out"/sample/*.jpg | head -n 1)
echo "== sample photo: $photo (covers the 50 degree training field of view, hence --fov 50)"

echo "== offline capture"
"$build/client/flashmat" capture "$photo" --fov 50 -o "$out/offline"

echo "== through the server"
work=$(mktemp -d)
server_pid=""
cleanup() {
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2> /dev/null; then
    kill -TERM "$server_pid" && wait "$server_pid" || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT
# Transparent huge pages for glibc's large blocks, as deploy/systemd's units set them.
GLIBC_TUNABLES=glibc.malloc.hugetlb=1 \
  "$build/server/flashmat-server" --port 0 --port-file "$work/port" --db "$work/captures.db" \
  --workers 1 --threads "$(nproc)" 2> "$work/server.log" &
server_pid=$!
for _ in $(seq 1 300); do  # the model loads in a few seconds; give up after 30 s
  [ -s "$work/port" ] && curl -fs "http://127.0.0.1:$(cat "$work/port")/readyz" > /dev/null && break
  kill -0 "$server_pid" 2> /dev/null || { cat "$work/server.log" >&2; exit 1; }
  sleep 0.1
done
url="http://127.0.0.1:$(cat "$work/port")"
curl -fs "$url/readyz" > /dev/null || { echo "server not ready" >&2; cat "$work/server.log" >&2; exit 1; }
FLASHMAT_URL="$url" "$build/client/flashmat" upload "$photo" --fov 50 -o "$out/server"
dir="$out/server/$(basename "${photo%.*}")"
id=$(sed -n 's/^  "id": "\(.*\)",$/\1/p' "$dir/capture.json" | head -n 1)
for preview in flash raking top; do
  curl -fs -o "$dir/render-$preview.png" "$url/v1/captures/$id/renders/$preview.png"
done
echo "== done: $out/offline and $dir (maps, input.png, render-{flash,raking,top}.png)"
