#!/usr/bin/env bash
# The retrain of the bundled model (issue 26; docs/training.md, "The
# retrain"): one planned recipe on today's training defaults and today's
# data, run over several sessions.
#
#   scripts/retrain.sh [WORK_DIR]          run (or continue) the recipe
#   scripts/retrain.sh --save [WORK_DIR]   copy the run's state into
#                                          weights/tiny-next/ to commit
#   scripts/retrain.sh --restart WORK_DIR  begin the recipe again in a new
#                                          work folder, not seeded from
#                                          weights/tiny-next/ (the next
#                                          --save replaces what is there)
#   scripts/retrain.sh --ship [WORK_DIR]   copy the finished run (its head
#                                          refit) into weights/tiny/, the
#                                          bundled weights: only once it
#                                          beat them on the test split
#
# Stages: data; pre-training on static multi-part objects; the articulated
# stage initialised from it (one cosine schedule over ART_STEPS steps; a
# session runs its share up to ART_STOP and stops with a checkpoint); then
# the articulation-head refit on frozen tokens (only once the articulated
# stage is complete). Every draw is seeded, and every stage resumes from its
# own RUN/checkpoint: run the script again to continue. A new work folder
# (a fresh machine) is seeded from weights/tiny-next/resume, a *light*
# checkpoint (weights, config and step, no optimizer state, so that a session adds
# one 9 MB copy of the weights to the repository rather than 24 MB):
# `art train --resume` restarts AdamW's moments there and ramps the
# learning rate back up over 100 steps. The bundled weights (weights/tiny)
# are replaced only when the finished run beats them on the test split.
set -euo pipefail
save=0
restart=0
ship=0
if [ "${1:-}" = "--save" ]; then save=1; shift; fi
if [ "${1:-}" = "--ship" ]; then ship=1; shift; fi
if [ "${1:-}" = "--restart" ]; then restart=1; shift; fi
work=${1:-runs/retrain}
art=${ART:-target/release/art}
next=weights/tiny-next
steps=${ART_STEPS:-12000}
stop=${ART_STOP:-$steps}

if [ "$save" = 1 ]; then
  ckpt=$work/articulated/checkpoint
  [ -f "$ckpt/state.json" ] || { echo "no articulated checkpoint in $work" >&2; exit 1; }
  rm -rf "$next/resume.tmp" && mkdir -p "$next/resume.tmp"
  cp "$ckpt"/model.safetensors "$ckpt"/model.json "$ckpt"/decoder.safetensors "$ckpt"/state.json \
    "$next/resume.tmp/"
  cp "$ckpt"/decoder.json "$next/resume.tmp/" 2>/dev/null || true
  rm -rf "$next/resume" && mv "$next/resume.tmp" "$next/resume"
  cp "$work/articulated/metrics.jsonl" "$next/training-metrics.jsonl"
  cp "$work/articulated/train.json" "$work/articulated/loss.png" "$work/articulated/psnr.png" "$next/"
  if [ -f "$work/pretrain/metrics.jsonl" ]; then
    cp "$work/pretrain/metrics.jsonl" "$next/pretrain-metrics.jsonl"
    cp "$work/pretrain/train.json" "$next/pretrain-train.json"
  fi
  latest=$(ls "$work/articulated/val/"*.png 2>/dev/null | tail -1 || true)
  if [ -n "$latest" ]; then cp "$latest" "$next/val-latest.png"; fi
  echo "saved step $(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["step"])' "$ckpt/state.json") into $next"
  exit 0
fi

if [ "$ship" = 1 ]; then
  refit=$work/refit
  [ -f "$refit/model.safetensors" ] || { echo "no refit in $work" >&2; exit 1; }
  rm -rf weights/tiny.tmp && mkdir -p weights/tiny.tmp
  cp "$refit"/model.safetensors "$refit"/model.json "$refit"/decoder.safetensors \
    "$refit"/decoder.json "$refit"/refit.json "$refit"/refit.jsonl "$refit"/refit.png \
    weights/tiny.tmp/
  cp "$work/articulated/train.json" "$work/articulated/loss.png" "$work/articulated/psnr.png" \
    weights/tiny.tmp/
  cp "$work/articulated/metrics.jsonl" weights/tiny.tmp/training-metrics.jsonl
  if [ -f "$work/pretrain/train.json" ]; then
    cp "$work/pretrain/train.json" weights/tiny.tmp/pretrain-train.json
    cp "$work/pretrain/metrics.jsonl" weights/tiny.tmp/pretrain-metrics.jsonl
  fi
  latest=$(ls "$work/articulated/val/"*.png 2>/dev/null | tail -1 || true)
  if [ -n "$latest" ]; then cp "$latest" "weights/tiny.tmp/val-$(basename "$latest" | tr _ -)"; fi
  rm -rf weights/tiny.old && mv weights/tiny weights/tiny.old && mv weights/tiny.tmp weights/tiny
  rm -rf weights/tiny.old
  echo "shipped $refit as weights/tiny (rebuild art: the binary embeds them)"
  exit 0
fi

mkdir -p "$work"
# 1. Data. Training: every articulated category (16), 300 objects × 2
#    sequences with randomised looks (the train split's default) and 100
#    more objects with plain looks (the test split's), 4 input views and 8
#    extra supervision views per state, 64² inputs and supervision; 400
#    static objects for pre-training. Validation (variants are compared
#    here) and test (the report of record, 35 objects per category = 560
#    samples) with plain looks and 4 novel views per state; `art benchmark
#    --looks` renders the test objects again with random looks.
"$art" generate --category all --count 300 --sequences 2 --views 4 --novel 0 \
  --res 64 --sup-res 64 -o "$work/data-train-random"
"$art" generate --category all --count 100 --seed 300 --views 4 --novel 0 --looks plain \
  --res 64 --sup-res 64 -o "$work/data-train-plain"
mkdir -p "$work/data-train"
for sample in "$work"/data-train-random/*/ "$work"/data-train-plain/*/; do
  ln -sfn "$(cd "$sample" && pwd)" "$work/data-train/$(basename "$sample")"
done
"$art" generate --category static --count 400 --views 4 --novel 0 \
  --res 64 --sup-res 64 -o "$work/data-static"
"$art" generate --category all --count 15 --split val --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-val"
"$art" generate --category all --count 35 --split test --views 4 --novel 4 \
  --res 64 --sup-res 64 -o "$work/data-test"

resume() { if [ -f "$1/checkpoint/state.json" ]; then echo --resume; fi; }
# A fresh work folder continues the committed run (a light checkpoint).
# A restart is not: it marks its folder so that running the script again
# there continues the new run, not the committed one.
if [ "$restart" = 1 ]; then touch "$work/.restart"; fi
if [ ! -f "$work/.restart" ] && [ ! -f "$work/articulated/checkpoint/state.json" ] \
  && [ -f "$next/resume/state.json" ]; then
  mkdir -p "$work/articulated/checkpoint"
  cp "$next"/resume/* "$work/articulated/checkpoint/"
  cp "$next/training-metrics.jsonl" "$work/articulated/metrics.jsonl"
fi
# 2. Pre-training (paper: "Pre-training stage"): the static objects,
#    rendering and box losses, 500 steps of 4 objects.
if [ ! -f "$work/articulated/checkpoint/state.json" ]; then
  "$art" train --preset tiny --data "$work/data-static" --stage pretrain --steps 500 \
    --batch 4 --rays 256 --lr 1e-3 --checkpoint-every 50 --val-every 0 -o "$work/pretrain" \
    --loss-weights lpips=0 $(resume "$work/pretrain")
fi
# 3. The articulated stage (paper: "Coarse-to-fine articulation training
#    stage"): all losses, one cosine schedule over $steps steps of 4 objects
#    (peak 1e-3, 500 warm-up steps; 1/β 20 → 200 and half-resolution
#    supervision for the first 30 %, both over the whole plan). Box ×4 with
#    the gIoU term (weight 1) from the start: the bundled run raised the box
#    weight twice as its box loss stalled, and its refit found gIoU helps.
#    LPIPS is off: on this CPU it doubles the step time.
"$art" train --preset tiny --data "$work/data-train" --stage articulated \
  --steps "$steps" --stop-at "$stop" --batch 4 --rays 256 --lr 1e-3 \
  --checkpoint-every 100 --val-every 500 --val "$work/data-val/storage_1000000_s0" \
  --loss-weights bbox=4,giou=1,motion=1,lpips=0 \
  $( [ -f "$work/articulated/checkpoint/state.json" ] && echo --resume \
     || echo --init "$work/pretrain/checkpoint/model.safetensors" ) \
  -o "$work/articulated"
# 4. The head refit (docs/training.md, "Head refit"), once the schedule is
#    complete.
done_steps=0
if [ -f "$work/articulated/checkpoint/state.json" ]; then
  done_steps=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["step"])' \
    "$work/articulated/checkpoint/state.json")
fi
if [ "$done_steps" -ge "$steps" ]; then
  "$art" refit --weights "$work/articulated/checkpoint" --data "$work/data-train" \
    --per-state --epochs 40 -o "$work/refit"
fi
