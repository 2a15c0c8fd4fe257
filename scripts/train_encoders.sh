#!/usr/bin/env bash
# The recipe of dmask's own mid-level encoders (docs/midlevel.md): one
# `dmask train-midlevel` per proxy task on the s1 train split of the default
# training dataset (scripts/make_datasets.sh train: tuning catalogs, seed 1),
# kept apart from every pose test set. Deterministic for the seed and --jobs.
# Prints one JSON line per task (losses, images, seconds).
#   bash scripts/train_encoders.sh [OUT_DIR] [TASK ...]
#   (default: models/midlevel; normal reshading depth edges autoencoding)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-models/midlevel}"
shift || true
tasks=("$@")
[[ ${#tasks[@]} -gt 0 ]] || tasks=(normal reshading depth edges autoencoding)
datasets="${DMASK_DATASETS:-out/datasets}"
bash scripts/setup.sh >/dev/null
bash scripts/make_datasets.sh "$datasets" train >/dev/null
source scripts/encoder_recipe.sh
mkdir -p "$out"
for task in "${tasks[@]}"; do
  read -r -a own <<<"$(shipped_options "$task")"
  build/cli/dmask train-midlevel --task "$task" --dataset "$datasets/train" \
    --annotations "$datasets/train/splits/pix3d_s1_train.json" --out "$out/$task.pt" \
    "${encoder_options[@]}" "${own[@]}" --json | tr -d '\n' && echo
  # Checkpoints are for resuming (rerun the script after a kill); the encoder is TASK.pt,
  # TASK.pt.decoder and TASK.pt.json.
  rm -f "$out/$task".pt.{encoder,decoder,optimizer}-* "$out/$task.pt.checkpoint.json"
done
