#!/usr/bin/env bash
# Mid-level encoders on this CPU (bench/RESULTS.md), 2 threads throughout:
#   bash bench/run_midlevel_bench.sh cost     training time per input size and width:
#                                             2 epochs of `--task normal` on a 1,000-image
#                                             dataset of the tuning catalogs (seed 11)
#   bash bench/run_midlevel_bench.sh choice   proxy quality per input size and width at equal
#                                             epochs (3) on the default training set's s1 train
#                                             split, measured on the held-out dataset
#   bash bench/run_midlevel_bench.sh full [TASK ...]
#                                             the shipped recipe (scripts/train_encoders.sh) per
#                                             task (default: all), timed, with peak memory; each encoder
#                                             measured on the held-out dataset; extraction speed
# Datasets: scripts/make_datasets.sh (train, heldout) into bench/out/synth/datasets.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-cost}"
bash scripts/setup.sh >/dev/null
catalogs=/usr/share/sweethome3d/furniture
datasets=bench/out/synth/datasets
out=bench/out/midlevel
mkdir -p "$out"
summary() {
  /usr/bin/python3 - "$@" <<'PY'
import json, sys
size, width, train_path = sys.argv[1], sys.argv[2], sys.argv[3]
run = json.load(open(train_path))
epochs = len(run["train_loss"])
line = (f"input {size}, width {width}: {run['seconds']:.1f} s for {epochs} epochs of "
        f"{run['train_images']} images (with loading the crops); validation L1 "
        + " -> ".join(f"{v:.4f}" for v in run["validation_loss"]))
if len(sys.argv) > 4:
    ev = json.load(open(sys.argv[4]))
    a = ev["angular_object"]
    line += (f"; held-out ({ev['images']} images, at {ev['eval_size']}): object angular error "
             f"mean {a['mean_deg']:.2f}, median {a['median_deg']:.2f} deg, "
             f"{100 * a['under_11_25']:.1f} % < 11.25; L1 crop {ev['l1_all']:.4f}")
print(line, flush=True)
PY
}
case "$mode" in
  cost)
    data="$out/data"
    build/cli/dmask synth --library "$catalogs/Scopia.sh3f" --library "$catalogs/BlendSwap-CC-0.sh3f" \
      --images 1000 --seed 11 --out "$data" --jobs 2 >/dev/null
    for config in "64 16" "64 32" "128 16" "128 32" "256 16"; do
      read -r size width <<<"$config"
      build/cli/dmask train-midlevel --task normal --dataset "$data" --out "$out/e.pt" \
        --input-size "$size" --width "$width" --epochs 2 --jobs 2 --json >"$out/run.json"
      summary "$size" "$width" "$out/run.json"
    done
    ;;
  choice)
    bash scripts/make_datasets.sh "$datasets" train heldout >/dev/null
    for config in "64 16" "64 32" "128 16"; do
      read -r size width <<<"$config"
      name="$out/choice_${size}_${width}"
      build/cli/dmask train-midlevel --task normal --dataset "$datasets/train" \
        --annotations "$datasets/train/splits/pix3d_s1_train.json" --out "$name.pt" \
        --input-size "$size" --width "$width" --epochs 3 --jobs 2 --json >"$name.train.json"
      build/cli/dmask eval-midlevel --encoder "$name.pt" --dataset "$datasets/heldout" \
        --jobs 2 --json >"$name.eval.json"
      summary "$size" "$width" "$name.train.json" "$name.eval.json"
    done
    ;;
  full)
    # The shipped recipe (scripts/train_encoders.sh), timed per task, then each
    # encoder measured on the held-out dataset, then feature extraction.
    bash scripts/make_datasets.sh "$datasets" train heldout >/dev/null
    full="$out/full"
    mkdir -p "$full"
    shift
    tasks=("$@")
    [[ ${#tasks[@]} -gt 0 ]] || tasks=(normal reshading depth edges autoencoding)
    for task in "${tasks[@]}"; do
      /usr/bin/time -f "%e %M" -o "$full/$task.time" env DMASK_DATASETS="$datasets" \
        bash scripts/train_encoders.sh "$full" "$task" >"$full/$task.train.json"
      build/cli/dmask eval-midlevel --encoder "$full/$task.pt" --dataset "$datasets/heldout" \
        --jobs 2 --sheet "$full/$task.sheet.png" --curves "$full/$task.curves.png" \
        --json >"$full/$task.eval.json"
    done
    /usr/bin/time -f "%e %M" -o "$full/features.time" build/cli/dmask features \
      --dataset "$datasets/heldout" --encoder "normal=$full/normal.pt" \
      --encoder "reshading=$full/reshading.pt" --out "$full/heldout.features" \
      --json >"$full/features.json"
    /usr/bin/python3 - "$full" <<'PY'
import json, os, sys
full = sys.argv[1]
print("| task | training (10 epochs) | peak memory | best validation L1 | held-out L1 crop / object | normal angular error on the object: mean, median, < 11.25° / 22.5° / 30° |")
print("|---|---|---|---|---|---|")
for task in ["normal", "reshading", "depth", "edges", "autoencoding"]:
    if not os.path.exists(f"{full}/{task}.eval.json"):
        continue
    train = json.load(open(f"{full}/{task}.train.json"))
    ev = json.load(open(f"{full}/{task}.eval.json"))
    rss = int(open(f"{full}/{task}.time").read().split()[1]) / 1024
    angular = "–"
    if "angular_object" in ev:
        a = ev["angular_object"]
        angular = (f"{a['mean_deg']:.1f}°, {a['median_deg']:.1f}°, {100 * a['under_11_25']:.1f} / "
                   f"{100 * a['under_22_5']:.1f} / {100 * a['under_30']:.1f} %")
    print(f"| {task} | {train['seconds'] / 60:.1f} min | {rss:.0f} MiB | "
          f"{min(train['validation_loss']):.4f} | {ev['l1_all']:.4f} / {ev['l1_object']:.4f} | {angular} |")
feats = json.load(open(f"{full}/features.json"))
seconds, rss = open(f"{full}/features.time").read().split()
print(f"\nfeatures (normal + reshading) of {feats['images']} held-out images: {feats['seconds']:.1f} s, "
      f"{feats['images'] / feats['seconds']:.0f} images/s with reading and cropping, peak {int(rss) / 1024:.0f} MiB")
PY
    ;;
  *) echo "unknown mode '$mode' (cost, choice, full)" >&2; exit 2 ;;
esac
