#!/usr/bin/env bash
# The recipe of the shipped pose model (models/pose, docs/pose.md): stage 1 and stage 2
# (compact) on the shipped encoders' features of the default training dataset's s2 train split
# (scripts/make_datasets.sh train: tuning catalogs, seed 1), seed 1, 2 threads; deterministic.
# Stage 1 also reads the object's mask at 32 x 32, and stage 2 weighs stage 1's 5 most probable
# azimuth bins (bench/RESULTS.md, "The object's mask in stage 1"). Stage 1 trains on the crops
# and their mirror images (--mirror-features: bench/RESULTS.md, "Mirroring served, and mirror
# augmentation in stage 1").
# Prints one JSON line per stage.
#   bash scripts/train_pose.sh [OUT_DIR]   (default: models/pose)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-models/pose}"
datasets="${DMASK_DATASETS:-out/datasets}"
work="${DMASK_WORK:-out/pose}"
bash scripts/setup.sh >/dev/null
bash scripts/make_datasets.sh "$datasets" train >/dev/null
mkdir -p "$work" "$out"
dmask=build/cli/dmask
[[ -f "$work/train.dmask" ]] ||
  $dmask precompute "$datasets/train" --cache "$work/train.dmask" --json >/dev/null
features="$work/train.midlevel.features" mirrored="$work/train.midlevel-mirror.features"
# Made again when an encoder is newer: the features must be the shipped encoders' own.
for view in plain mirror; do
  file=$features flag=()
  [[ $view == mirror ]] && file=$mirrored flag=(--mirror)
  [[ -f "$file" && "$file" -nt models/midlevel/normal.pt && "$file" -nt models/midlevel/reshading.pt ]] ||
    $dmask features --dataset "$datasets/train" --encoder normal=models/midlevel/normal.pt \
      --encoder reshading=models/midlevel/reshading.pt "${flag[@]}" --out "$file" --json >/dev/null
done
split=(--dataset "$datasets/train" --annotations "$datasets/train/splits/pix3d_s2_train.json"
       --features "$features" --out "$out" --seed 1 --jobs 2 --json)
$dmask train --stage 1 "${split[@]}" --mask-side 32 --mirror-features "$mirrored" | tr -d '\n' && echo
$dmask train --stage 2 "${split[@]}" --cache "$work/train.dmask" --candidates 5 | tr -d '\n' && echo
# Checkpoints are for resuming; the model is stage{1,2}.pt with their JSON.
rm -f "$out"/stage[12].weights-* "$out"/stage[12].optimizer-* "$out"/stage[12].checkpoint.json
