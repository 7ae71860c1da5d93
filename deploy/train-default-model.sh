#!/usr/bin/env bash
# Retrains the shipped model (models/default.safetensors) from scratch on this CPU, with the
# schedule and seeds in models/README.md: stage 1 at 128x128, then the same run resumed for
# stage 2 at STAGE2_RESOLUTION. Both stages use the mixed loss (rendering + 0.1 map L1).
# Step counts, not minutes, bound the stages, so a rerun repeats the same batches; the shipped
# run took STAGE1_STEPS steps in its first 30 minutes and the rest in the following 85.
#
# usage: deploy/train-default-model.sh [RUN_DIR]    (default runs/default; resumable: run it
#        again after Ctrl-C and it continues from the last checkpoint)
# environment: THREADS (default 2), FLASHMAT_BUILD_DIR (default build)
# Result: RUN_DIR/model.safetensors, log.csv, loss.png; copy the model to models/ yourself.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
run=${1:-$root/runs/default}
threads=${THREADS:-2}

STAGE1_STEPS=${STAGE1_STEPS:-2288}
STAGE2_STEPS=${STAGE2_STEPS:-4443}
STAGE2_RESOLUTION=${STAGE2_RESOLUTION:-256}

cmake --build "$build" --target flashmat-train > /dev/null
common=(--out "$run" --width 0.25 --depth 7 --lr 2e-4 --loss mixed --bf16 --threads "$threads"
        --seed 1 --log-every 50 --eval-every 500 --eval-samples 32)
"$build/core/flashmat-train" "${common[@]}" --resolution 128 --steps "$STAGE1_STEPS"
"$build/core/flashmat-train" "${common[@]}" --resolution "$STAGE2_RESOLUTION" --steps "$STAGE2_STEPS"
echo "== trained: $run/model.safetensors (evaluate: build/core/flashmat-eval --model $run/model.safetensors)"
