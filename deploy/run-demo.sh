#!/usr/bin/env bash
# The main job, from a fresh Debian 12 checkout: install dependencies, build, and make sample
# flash photos with their ground-truth maps using the project's own material generator.
# (The server + client round trip replaces this once the capture service lands: issue 5.)
# Output: out/demo/ (dataset PNGs: photo | normal | diffuse | roughness | specular, and contact
# sheets per material class).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
out=${FLASHMAT_DEMO_OUT:-$root/out/demo}

bash "$root/deploy/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" -j "$(nproc)" --target flashmat-synth

rm -rf "$out" && mkdir -p "$out"
"$build/core/flashmat-synth" --count 8 --seed 7 --out "$out/samples"
"$build/core/flashmat-synth" --contact-sheet "$out/sheets" --seed 7
echo "== done: samples in $out/samples, contact sheets in $out/sheets"
