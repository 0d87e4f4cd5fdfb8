#!/usr/bin/env bash
# The training plan of the bundled default weights (docs/training.md):
# data, pre-training on static multi-part objects, the articulated stage
# initialised from it, then the articulation-head refit on frozen tokens
# (RUN/refit is the weights folder that weights/tiny holds). Every step is deterministic (seeded) and
# resumable: run it again to continue where it stopped (each stage resumes
# from RUN/checkpoint). Usage: scripts/train_default.sh [WORK_DIR]
set -euo pipefail
work=${1:-runs}
art=${ART:-target/release/art}
mkdir -p "$work"
# The seven categories the bundled weights know (`all` now has more).
original=laptop,dishwasher,fridge,drawer-cabinet,bucket,microwave,storage
# Training split: 7 articulated categories × 400 objects × 2 sequences, and
# 400 static objects for pre-training; 64² inputs and supervision, 4 views
# per state, no novel views (training never reads them). No extra
# supervision views: the bundled run was trained before they existed (the
# train split's default is now 8 per state; docs/experiments.md), and plain
# looks (the train split's default is now random looks): this script
# reproduces it.
"$art" generate --category "$original" --count 400 --sequences 2 --views 4 --novel 0 \
  --supervision-views 0 --looks plain --res 64 --sup-res 64 -o "$work/data-train"
"$art" generate --category static --count 400 --views 4 --novel 0 \
  --supervision-views 0 --looks plain --res 64 --sup-res 64 -o "$work/data-static"
# Test split (seeds training never touches), with novel views for PSNR.
"$art" generate --category "$original" --count 15 --split test --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-test"
# Validation split, the same size (its own seed range): where variants of a
# stage are compared, so that the test split only reports.
"$art" generate --category "$original" --count 15 --split val --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-val"
# A larger validation set, 50 more objects per category from the validation
# seed range (15-64): the 105-sample splits decide motion-type accuracy by a
# few storage parts, so variants are also compared here.
"$art" generate --category "$original" --count 50 --seed 15 --split val --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-val-large"
# A larger test split (session 13), 50 more objects per category from the
# test seed range (15-64), and the report of record over all 455 test
# samples: a folder that links both test folders' samples.
"$art" generate --category "$original" --count 50 --seed 15 --split test --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-test-large"
mkdir -p "$work/data-test-all"
for sample in "$work"/data-test/*/ "$work"/data-test-large/*/; do
  ln -sfn "$(cd "$sample" && pwd)" "$work/data-test-all/$(basename "$sample")"
done
resume() { if [ -f "$1/checkpoint/state.json" ]; then echo --resume; fi; }
# Across sessions: the committed state of the articulated run
# (weights/tiny-run/resume: parameters with their ids, optimizer, step and RNG,
# the run's model.json; the decoder beside it) seeds RUN/checkpoint when the
# run folder is new, so the run continues where the last session stopped.
if [ ! -f "$work/articulated/checkpoint/state.json" ] && [ -f weights/tiny-run/resume/state.json ]; then
  mkdir -p "$work/articulated/checkpoint"
  cp weights/tiny/decoder.* weights/tiny-run/resume/* "$work/articulated/checkpoint/"
  cp weights/tiny-run/training-metrics.jsonl "$work/articulated/metrics.jsonl"
fi
# Pre-training, unless the articulated stage (which starts from it) is under way.
if [ ! -f "$work/articulated/checkpoint/state.json" ]; then
  "$art" train --preset tiny --data "$work/data-static" --stage pretrain --steps 600 \
    --batch 4 --rays 256 --lr 1e-3 --checkpoint-every 50 --val-every 0 -o "$work/pretrain" \
    --loss-weights lpips=0 $(resume "$work/pretrain")
fi
# The articulated stage, in three phases with their own schedules (each
# phase resumes the same run; docs/training.md says why they changed):
#  1. steps 0–3,400 of a cosine planned over 20,000 steps, box ×2, motion 0.5;
#  2. from 3,400 a cosine over 8,600 steps in all, box ×4, motion 1;
#  3. from 8,600 a warm restart: a cosine over 12,000 steps in all, box ×8
#     (the bundled weights stopped it at ART_STOP, see docs/training.md).
articulated() {
  "$art" train --preset tiny --data "$work/data-train" --stage articulated \
    --batch 4 --rays 256 --lr 1e-3 --checkpoint-every 100 \
    --val-every 500 --val "$work/data-test/storage_2000000_s0" \
    $( [ -f "$work/articulated/checkpoint/state.json" ] && echo --resume \
       || echo --init "$work/pretrain/checkpoint/model.safetensors" ) \
    -o "$work/articulated" "$@"
}
articulated --steps 20000 --stop-at 3400 --loss-weights bbox=2,motion=0.5,lpips=0
articulated --steps 8600 --loss-weights bbox=4,motion=1,lpips=0
articulated --steps 12000 --stop-at "${ART_STOP:-12000}" --loss-weights bbox=8,motion=1,lpips=0
# The head refit: the network frozen, its articulation tokens and final
# image tokens of every training sample cached, the articulation head (with
# the upper-limit output added) and a readout block (articulation tokens
# querying the image tokens, once per state on that state's views alone)
# trained on them; every 10th training object held out picks the epoch.
# (When the run folder was seeded from weights/tiny-run/resume, the articulated
# calls above had no step left to run and only exported its weights.)
"$art" refit --weights "$work/articulated/checkpoint" --data "$work/data-train" \
  --per-state --epochs 40 -o "$work/refit"
