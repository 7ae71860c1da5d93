#!/usr/bin/env bash
# Retrains the shipped model (models/default.safetensors) from scratch on this CPU, with the
# schedule and seeds in models/README.md: stage 1 at 128x128, then the same run resumed for
# stage 2 at STAGE2_RESOLUTION, both with the mixed loss (rendering + 0.1 map L1) at a constant
# rate; stage 3 fine-tunes the stage-2 weights at 256x256 with STAGE3_LOSS and a cosine rate
# decay. Step counts, not minutes, bound the stages, so a rerun repeats the same batches; the
# shipped run took STAGE1_STEPS steps in its first 30 minutes, stage 2 the following 85 and
# stage 3 the last 35 (its decay was planned over 1,300 steps and the budget ended it at 1,150).
#
# usage: deploy/train-default-model.sh [RUN_DIR]    (default runs/default; resumable: run it
#        again after Ctrl-C and it continues from the last checkpoint)
# environment: THREADS (default 2), FLASHMAT_BUILD_DIR (default build)
# Result: RUN_DIR/finetune/model.safetensors (log.csv, loss.png beside it; stages 1-2 in
# RUN_DIR); copy the model to models/ yourself.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${FLASHMAT_BUILD_DIR:-$root/build}
run=${1:-$root/runs/default}
threads=${THREADS:-2}

STAGE1_STEPS=${STAGE1_STEPS:-2288}
STAGE2_STEPS=${STAGE2_STEPS:-4443}
STAGE2_RESOLUTION=${STAGE2_RESOLUTION:-256}
STAGE3_STEPS=${STAGE3_STEPS:-1150}
STAGE3_LOSS=${STAGE3_LOSS:-mixed}

cmake --build "$build" --target flashmat-train > /dev/null
common=(--width 0.25 --depth 7 --lr 2e-4 --bf16 --threads "$threads" --seed 1 --log-every 50
        --eval-samples 32)
"$build/core/flashmat-train" "${common[@]}" --out "$run" --loss mixed --eval-every 500 \
  --resolution 128 --steps "$STAGE1_STEPS"
"$build/core/flashmat-train" "${common[@]}" --out "$run" --loss mixed --eval-every 500 \
  --resolution "$STAGE2_RESOLUTION" --steps "$STAGE2_STEPS"
"$build/core/flashmat-train" "${common[@]}" --out "$run/finetune" --init "$run/model.safetensors" \
  --loss "$STAGE3_LOSS" --lr-final 1e-5 --lr-decay-steps 1300 --eval-every 250 --resolution 256 \
  --steps "$STAGE3_STEPS"
echo "== trained: $run/finetune/model.safetensors" \
  "(evaluate: build/core/flashmat-eval --model $run/finetune/model.safetensors)"
