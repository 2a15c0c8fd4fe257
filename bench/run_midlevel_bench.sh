#!/usr/bin/env bash
# Mid-level encoder training cost on this CPU (bench/RESULTS.md): one epoch of
# `dmask train-midlevel --task normal` per input size and width, on a
# 1,000-image dataset of the tuning catalogs (made once, seed 11), 2 threads.
#   bash bench/run_midlevel_bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
catalogs=/usr/share/sweethome3d/furniture
data=bench/out/midlevel/data
mkdir -p bench/out/midlevel
build/cli/dmask synth --library "$catalogs/Scopia.sh3f" --library "$catalogs/BlendSwap-CC-0.sh3f" \
  --images 1000 --seed 11 --out "$data" --jobs 2 >/dev/null
for config in "64 16" "64 32" "128 16" "128 32" "256 16"; do
  read -r size width <<<"$config"
  build/cli/dmask train-midlevel --task normal --dataset "$data" --out bench/out/midlevel/e.pt \
    --input-size "$size" --width "$width" --epochs 2 --jobs 2 --json >bench/out/midlevel/run.json
  /usr/bin/python3 - "$size" "$width" bench/out/midlevel/run.json <<'PY'
import json, sys
size, width, path = sys.argv[1], sys.argv[2], sys.argv[3]
run = json.load(open(path))
print(f"input {size}, width {width}: {run['seconds']:.1f} s for 2 epochs of "
      f"{run['train_images']} images (with loading the crops); validation L1 "
      f"{run['validation_loss'][0]:.4f} -> {run['validation_loss'][1]:.4f}")
PY
done
