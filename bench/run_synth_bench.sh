#!/usr/bin/env bash
# Synthetic data engine throughput (bench/RESULTS.md): images per second with
# every output, on the tuning catalogs, 2 jobs, at 256x256 and 512x512; with
# `full`, also the time to make the default training set
# (scripts/make_datasets.sh train: 10,000 images, larger side 256).
#   bash bench/run_synth_bench.sh [full]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
catalogs=/usr/share/sweethome3d/furniture
libraries=(--library "$catalogs/Scopia.sh3f" --library "$catalogs/BlendSwap-CC-0.sh3f")
scratch=bench/out/synth
rm -rf "$scratch"
mkdir -p "$scratch"
for run in "256 400" "512 100"; do
  read -r size images <<<"$run"
  build/cli/dmask synth "${libraries[@]}" --out "$scratch/s$size" --images "$images" --seed 1 \
    --size "$size" --square --jobs 2 --json >"$scratch/s$size.json"
  /usr/bin/python3 - "$scratch/s$size.json" "$size" "$scratch/s$size" <<'PY'
import json, os, sys
summary = json.load(open(sys.argv[1]))
size, root = sys.argv[2], sys.argv[3]
def folder_bytes(path):
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)
models = folder_bytes(os.path.join(root, "model"))
images = folder_bytes(root) - models
print(f"{size}x{size}: {summary['images']} images in {summary['seconds']:.1f} s = "
      f"{summary['images'] / summary['seconds']:.1f} images/s (2 jobs, all outputs), "
      f"{images / summary['images'] / 1024:.0f} KiB per image on disk "
      f"(+ {models / 2**20:.0f} MiB of model OBJs, written once per model)")
PY
done
if [[ ${1:-} == full ]]; then
  start=$(date +%s)
  bash scripts/make_datasets.sh "$scratch/datasets" train
  echo "default training set (10,000 images, larger side 256, real aspect ratios): $(( $(date +%s) - start )) s"
fi
