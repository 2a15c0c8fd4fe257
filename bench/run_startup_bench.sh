#!/usr/bin/env bash
# Start-up cost of dmask, dmask-net and dmask-client (bench/startup_bench.cc):
# wall time of whole processes on the default cache, which this script
# precomputes and indexes under bench/out/startup/ unless CACHE is given (with
# its index beside it). The query is one of the cache's own 128x128 D-masks.
#   bash bench/run_startup_bench.sh [CACHE]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --bench
out=bench/out/startup
mkdir -p "$out"
cache=${1:-$out/default.dmask}
if [[ ! -f "$cache" ]]; then
  build/cli/dmask precompute --cache "$cache" --json > "$out/precompute.json"
  build/cli/dmask index build --cache "$cache" --json > "$out/index.json"
fi
rm -rf "$out/masks"
build/cli/dmask export --cache "$cache" --out "$out/masks" > /dev/null
mask=$(find "$out/masks" -name 'azimuth_3_Elevation2.png' | sort | head -1)
build/bench/dmask_startup_bench --bin build --cache "$cache" --mask "$mask" | tee "$out/startup.json"
