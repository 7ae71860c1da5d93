#!/usr/bin/env bash
# Retrains the shipped model (models/default.safetensors) from scratch on this CPU, with the
# schedule and seeds in models/README.md: one run with the mixed loss (rendering + 0.1 map L1)
# and one cosine learning-rate decay from 2e-4 to 1e-5 planned over DECAY_STEPS steps; its
# first STAGE1_STEPS steps train on 128x128 crops, the rest on 256x256 (the run is resumed at
# the larger size) up to TOTAL_STEPS. Step counts bound the stages, so a rerun repeats the
# shipped run's batches: that run had minute limits of 30 and 125 (2 threads of the
# development machine), which stopped it at the step counts below. The minute limits here
# only guard a slower machine.
#
# usage: deploy/train-default-model.sh [RUN_DIR]    (default runs/default; resumable: run it
#        again after Ctrl-C and it continues from the last checkpoint)
# environment: THREADS (default 2), FLASHMAT_BUILD_DIR (default build), STAGE1_STEPS,
#              TOTAL_STEPS, DECAY_STEPS, STAGE1_MINUTES, TOTAL_MINUTES
# Result: RUN_DIR/model.safetensors (log.csv, loss.png beside it); copy it to models/ yourself.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
run=${1:-$root/runs/default}
threads=${THREADS:-2}

STAGE1_STEPS=${STAGE1_STEPS:-7136}
TOTAL_STEPS=${TOTAL_STEPS:-13877}
DECAY_STEPS=${DECAY_STEPS:-15800}
STAGE1_MINUTES=${STAGE1_MINUTES:-40}
TOTAL_MINUTES=${TOTAL_MINUTES:-150}

cmake --build "$build" --target flashmat-train > /dev/null
common=(--width 0.25 --depth 7 --loss mixed --lr 2e-4 --lr-final 1e-5
        --lr-decay-steps "$DECAY_STEPS" --bf16 --threads "$threads" --seed 1 --log-every 50
        --eval-every 500 --eval-samples 32 --out "$run")
"$build/core/flashmat-train" "${common[@]}" --resolution 128 --steps "$STAGE1_STEPS" \
  --max-minutes "$STAGE1_MINUTES"
"$build/core/flashmat-train" "${common[@]}" --resolution 256 --steps "$TOTAL_STEPS" \
  --max-minutes "$TOTAL_MINUTES"
echo "== trained: $run/model.safetensors" \
  "(evaluate: build/core/flashmat-eval --model $run/model.safetensors)"
