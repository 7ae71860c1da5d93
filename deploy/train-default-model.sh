#!/usr/bin/env bash
# Retrains the shipped model (models/default.safetensors) from scratch on this CPU, with the
# schedule and seeds in models/README.md: one run with the mixed loss (rendering + 0.1 map L1)
# and one cosine learning-rate decay from 2e-4 to 1e-5 planned over DECAY_STEPS steps; its
# first STAGE1_STEPS steps train on 128x128 crops, the rest on 256x256 (the run is resumed at
# the larger size) up to TOTAL_STEPS. Then a fine-tune from its weights (RUN_DIR/finetune):
# fresh optimiser, new data seed, 256x256, cosine decay from 1.7e-5 to 1e-6 planned over 2,000
# steps, FINETUNE_STEPS steps. Step counts bound the stages, so a rerun repeats the shipped
# run's batches: that run had minute limits of 30, 125 and 25 (2 threads of the development
# machine), which stopped it at the step counts below. The minute limits here only guard a
# slower machine.
#
# usage: deploy/train-default-model.sh [RUN_DIR]    (default runs/default; resumable: run it
#        again after Ctrl-C and it continues from the last checkpoint)
# environment: THREADS (default 2), FLASHMAT_BUILD_DIR (default build), STAGE1_STEPS,
#              TOTAL_STEPS, DECAY_STEPS, FINETUNE_STEPS, STAGE1_MINUTES, TOTAL_MINUTES,
#              FINETUNE_MINUTES
# Result: RUN_DIR/finetune/model.safetensors (log.csv, loss.png beside it; the run before the
# fine-tune is RUN_DIR/model.safetensors); copy it to models/ yourself.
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
FINETUNE_STEPS=${FINETUNE_STEPS:-1911}
FINETUNE_MINUTES=${FINETUNE_MINUTES:-35}

cmake --build "$build" --target flashmat-train > /dev/null
common=(--width 0.25 --depth 7 --loss mixed --lr 2e-4 --lr-final 1e-5
        --lr-decay-steps "$DECAY_STEPS" --bf16 --threads "$threads" --seed 1 --log-every 50
        --eval-every 500 --eval-samples 32 --out "$run")
"$build/core/flashmat-train" "${common[@]}" --resolution 128 --steps "$STAGE1_STEPS" \
  --max-minutes "$STAGE1_MINUTES"
"$build/core/flashmat-train" "${common[@]}" --resolution 256 --steps "$TOTAL_STEPS" \
  --max-minutes "$TOTAL_MINUTES"
"$build/core/flashmat-train" --width 0.25 --depth 7 --loss mixed --lr 1.7e-5 --lr-final 1e-6 \
  --lr-decay-steps 2000 --bf16 --threads "$threads" --seed 2 --log-every 50 --eval-every 500 \
  --eval-samples 32 --init "$run/model.safetensors" --resolution 256 \
  --steps "$FINETUNE_STEPS" --max-minutes "$FINETUNE_MINUTES" --out "$run/finetune"
echo "== trained: $run/finetune/model.safetensors" \
  "(evaluate: build/core/flashmat-eval --model $run/finetune/model.safetensors)"
