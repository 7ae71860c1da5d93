#!/usr/bin/env bash
# Retrains the shipped model (models/default.safetensors) on this CPU, with the schedule and
# seeds in models/README.md, in sixteen parts, each on the generator version it was trained on
# (flashmat-train --generator-version; synth.h SynthConfig::for_version). Versions 4 and 5 are
# settings of the code that drew them, so parts 4-16 should repeat the shipped runs' batches
# (not checked batch for batch against the old builds); versions 2 and 3 draw the same
# distributions, not the same batches (their code drew fewer random numbers); version 1 is
# gone, so part 1 trains on version 2:
#
# 1. Schedule D (sessions 5-6), from scratch: one run with the mixed loss (rendering + 0.1 map
#    L1) and one cosine learning-rate decay from 2e-4 to 1e-5 planned over DECAY_STEPS steps;
#    its first STAGE1_STEPS steps train on 128x128 crops, the rest on 256x256 (the run is
#    resumed at the larger size) up to TOTAL_STEPS. Then a fine-tune from its weights
#    (RUN_DIR/finetune): fresh optimiser, new data seed, 256x256, cosine decay from 1.7e-5 to
#    1e-6 planned over 2,000 steps, FINETUNE_STEPS steps. The shipped D saw generator version 1
#    (flashmat-synth/1), which this tree no longer has: part 1 trains on version 2.
# 2. Schedule E (session 7), on generator version 2 (realistic relief, glossy finishes,
#    metering, highlight roll-off): E1 from part 1's result (or from INIT, e.g. the shipped D
#    weights kept elsewhere), mixed loss + 1.0 normal L1, 1e-4 -> 2e-5 planned over 1,500
#    steps, E1_STEPS steps on 1 thread; then E2 from E1, same loss, 1e-4 -> 1e-6 planned over
#    E2_STEPS steps, 2 threads. (The shipped E2 was planned over 5,500 steps and re-planned to
#    3,800 at its step 1,293, so its first 1,293 rates were a little higher than a rerun's.)
# 3. Schedule F (session 8), on generator version 3 (version 2 plus phone white balance,
#    sharpening and JPEG): from E2, same loss, data seed 5, cosine 5e-5 -> 1e-6 planned over
#    6,000 steps, F_STEPS steps (the shipped F stopped at its 130-minute limit at 4,794).
# 4. Schedule G (sessions 9-10), on generator version 4 (near-black glossy finishes): from F,
#    same loss, data seed 6, cosine 5e-5 -> 1e-6 planned over 4,000 steps, G_STEPS steps (the
#    shipped G was stopped and exported at 3,186).
# 5. Schedule H (sessions 13-14), on generator version 4: from G, the same loss with the
#    normal L1 weighted 3 (G: 1), data seed 7, cosine 5e-5 -> 1e-6 over 4,000 steps.
# 6. Schedule J (session 15), on generator version 4: from H, the same loss, data seed 9,
#    cosine 5e-5 -> 1e-6 over 4,500 steps, one thread.
# 7. Schedule K (session 16), on generator version 5 (metering up to full strength): from J,
#    the same loss, data seed 10, cosine 5e-5 -> 1e-6 over 2,000 steps. The shipped K ran in
#    float32 (a CPU without native bf16; --bf16 then runs float32 by itself).
# 8. Schedule N (session 19), on generator version 6 (dark glossy finishes metered up to
#    strength 2): from K, the same loss, data seed 12, cosine 5e-5 -> 1e-6 over 2,500 steps,
#    float32.
# 9. Schedule P (session 22), on generator version 6: from N, the same loss, data seed 14,
#    cosine 5e-5 -> 1e-6 over 3,000 steps, float32.
# 10. Schedule T (session 23), on generator version 6 with half the finishable materials given
#    a glossy finish in the training batches (--gloss-share 0.5; the version's own share is
#    0.3): from P, the same loss, data seed 15, cosine 5e-5 -> 1e-6 over 3,000 steps, float32.
# 11. Schedule V (session 25), on generator version 10 (half the glossy finishes level the
#    material's relief) with --gloss-share 0.5: from T, the same loss, data seed 17, cosine
#    5e-5 -> 1e-6 over 3,000 steps, float32.
# 12. Schedule X (session 26), on generator version 10 with --gloss-share 0.5: from V, the same
#    loss plus the imprint term (--imprint-weight 1: large-scale patterns in the diffuse and
#    roughness), data seed 18, cosine 5e-5 -> 1e-6 over 3,000 steps, float32.
# 13. Schedule XB (session 26): from X, the same, data seed 19.
# 14. Schedule XC (session 27): from XB, the same, data seed 20.
# 15. Schedule Y (session 28), on generator version 12 (version 10 plus rift-sawn woods and a
#    flash beam falling off towards the photo's edges): from XC, the same loss and share,
#    data seed 21.
# 16. Schedule Y3 (session 29): from Y, the same, data seed 23 (Y2, seed 22, did not ship).
#
# Step counts bound the stages (the minute limits only guard a slower machine), so a stage on
# versions 4-6 repeats the shipped stage's batches; its weights repeat the shipped ones only
# from the shipped previous stage's weights, since parts 1-3 cannot repeat theirs. The shipped
# E1 saw version 2 before the highlight roll-off was added; a rerun's E1 has the roll-off.
#
# usage: deploy/train-default-model.sh [RUN_DIR]    (default runs/default; resumable: run it
#        again after Ctrl-C and it continues from the last checkpoint)
# environment: THREADS (default 2), FLASHMAT_BUILD_DIR (default build), STAGE1_STEPS,
#              TOTAL_STEPS, DECAY_STEPS, FINETUNE_STEPS, STAGE1_MINUTES, TOTAL_MINUTES,
#              FINETUNE_MINUTES, INIT (skip part 1 and start E1 from these weights),
#              E1_STEPS, E2_STEPS, F_STEPS, G_STEPS
# Result: RUN_DIR/y3/model.safetensors (log.csv, loss.png beside it); copy it to models/
# yourself.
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

E1_STEPS=${E1_STEPS:-827}
E2_STEPS=${E2_STEPS:-3800}
F_STEPS=${F_STEPS:-4794}
G_STEPS=${G_STEPS:-3186}

cmake --build "$build" --target flashmat-train > /dev/null
init=${INIT:-}
if [ -z "$init" ]; then
common=(--generator-version 2 --width 0.25 --depth 7 --loss mixed --lr 2e-4 --lr-final 1e-5
        --lr-decay-steps "$DECAY_STEPS" --bf16 --threads "$threads" --seed 1 --log-every 50
        --eval-every 500 --eval-samples 32 --out "$run")
"$build/core/flashmat-train" "${common[@]}" --resolution 128 --steps "$STAGE1_STEPS" \
  --max-minutes "$STAGE1_MINUTES"
"$build/core/flashmat-train" "${common[@]}" --resolution 256 --steps "$TOTAL_STEPS" \
  --max-minutes "$TOTAL_MINUTES"
"$build/core/flashmat-train" --generator-version 2 --width 0.25 --depth 7 --loss mixed --lr 1.7e-5 --lr-final 1e-6 \
  --lr-decay-steps 2000 --bf16 --threads "$threads" --seed 2 --log-every 50 --eval-every 500 \
  --eval-samples 32 --init "$run/model.safetensors" --resolution 256 \
  --steps "$FINETUNE_STEPS" --max-minutes "$FINETUNE_MINUTES" --out "$run/finetune"
init=$run/finetune/model.safetensors
fi

e_common=(--width 0.25 --depth 7 --loss mixed --normal-weight 1.0 --bf16 --log-every 50
          --eval-samples 32 --resolution 256)
late=(--width 0.25 --depth 7 --loss mixed --normal-weight 3.0 --bf16 --log-every 50
      --eval-samples 32 --resolution 256)
"$build/core/flashmat-train" "${e_common[@]}" --generator-version 2 --lr 1e-4 --lr-final 2e-5 --lr-decay-steps 1500 \
  --threads 1 --seed 3 --eval-every 500 --init "$init" --steps "$E1_STEPS" --max-minutes 40 \
  --out "$run/e1"
"$build/core/flashmat-train" "${e_common[@]}" --generator-version 2 --lr 1e-4 --lr-final 1e-6 --lr-decay-steps "$E2_STEPS" \
  --threads "$threads" --seed 4 --eval-every 1000 --init "$run/e1/model.safetensors" \
  --steps "$E2_STEPS" --max-minutes 100 --out "$run/e2"
"$build/core/flashmat-train" "${e_common[@]}" --generator-version 3 --lr 5e-5 --lr-final 1e-6 --lr-decay-steps 6000 \
  --threads "$threads" --seed 5 --eval-every 1000 --init "$run/e2/model.safetensors" \
  --steps "$F_STEPS" --max-minutes 160 --out "$run/f"
"$build/core/flashmat-train" "${e_common[@]}" --generator-version 4 --lr 5e-5 --lr-final 1e-6 --lr-decay-steps 4000 \
  --threads "$threads" --seed 6 --eval-every 1000 --init "$run/f/model.safetensors" \
  --steps "$G_STEPS" --max-minutes 240 --out "$run/g"
"$build/core/flashmat-train" "${late[@]}" --generator-version 4 --lr 5e-5 --lr-final 1e-6 \
  --lr-decay-steps 4000 --threads "$threads" --seed 7 --eval-every 1000 \
  --init "$run/g/model.safetensors" --steps 4000 --max-minutes 330 --out "$run/h"
"$build/core/flashmat-train" "${late[@]}" --generator-version 4 --lr 5e-5 --lr-final 1e-6 \
  --lr-decay-steps 4500 --threads 1 --seed 9 --eval-every 1000 \
  --init "$run/h/model.safetensors" --steps 4500 --max-minutes 330 --out "$run/j"
"$build/core/flashmat-train" "${late[@]}" --generator-version 5 --lr 5e-5 --lr-final 1e-6 \
  --lr-decay-steps 2000 --threads "$threads" --seed 10 --eval-every 500 \
  --init "$run/j/model.safetensors" --steps 2000 --max-minutes 200 --out "$run/k"
"$build/core/flashmat-train" "${late[@]}" --generator-version 6 --lr 5e-5 --lr-final 1e-6 \
  --lr-decay-steps 2500 --threads "$threads" --seed 12 --eval-every 500 \
  --init "$run/k/model.safetensors" --steps 2500 --max-minutes 200 --out "$run/n"
"$build/core/flashmat-train" "${late[@]}" --generator-version 6 --lr 5e-5 --lr-final 1e-6 \
  --lr-decay-steps 3000 --threads "$threads" --seed 14 --eval-every 1000 \
  --init "$run/n/model.safetensors" --steps 3000 --max-minutes 200 --out "$run/p"
"$build/core/flashmat-train" "${late[@]}" --generator-version 6 --gloss-share 0.5 --lr 5e-5 \
  --lr-final 1e-6 --lr-decay-steps 3000 --threads "$threads" --seed 15 --eval-every 1000 \
  --init "$run/p/model.safetensors" --steps 3000 --max-minutes 200 --out "$run/t"
"$build/core/flashmat-train" "${late[@]}" --generator-version 10 --gloss-share 0.5 --lr 5e-5 \
  --lr-final 1e-6 --lr-decay-steps 3000 --threads "$threads" --seed 17 --eval-every 1000 \
  --init "$run/t/model.safetensors" --steps 3000 --max-minutes 200 --out "$run/v"
# Parts 12-16: the imprint term, half of the finishable materials glossy, 3,000 steps each.
# imprint_stage VERSION SEED FROM TO: from RUN_DIR/FROM's weights into RUN_DIR/TO.
imprint_stage() {
  "$build/core/flashmat-train" "${late[@]}" --imprint-weight 1.0 --generator-version "$1" \
    --gloss-share 0.5 --lr 5e-5 --lr-final 1e-6 --lr-decay-steps 3000 --threads "$threads" \
    --seed "$2" --eval-every 1000 --init "$run/$3/model.safetensors" --steps 3000 \
    --max-minutes 200 --out "$run/$4"
}
imprint_stage 10 18 v x
imprint_stage 10 19 x xb
imprint_stage 10 20 xb xc
imprint_stage 12 21 xc y
imprint_stage 12 23 y y3
echo "== trained: $run/y3/model.safetensors" \
  "(evaluate: build/core/flashmat-eval --model $run/y3/model.safetensors)"
