#!/usr/bin/env bash
# Index scaling to 1 M gallery masks (bench/RESULTS.md): renders the default
# catalogs on a dense grid (36 azimuths x 15 elevations, 93 k masks) if
# needed, tops it up with augmented copies, and measures each size.
#   bash bench/run_index_scaling.sh [SIZES] [QUERIES]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes="${1:-10000,100000,1000000}"
queries="${2:-300}"
bash scripts/setup.sh >/dev/null
mkdir -p bench/out
cache=bench/out/dense.dmask
[[ -f $cache ]] || build/cli/dmask precompute --cache "$cache" --azimuth-bins 36 \
  --elevation-bins 15 --jobs 2 >/dev/null
build/bench/dmask_index_scaling_bench --cache "$cache" --sizes "$sizes" --queries "$queries" \
  --exact-queries 20 --json-out bench/out/index_scaling.json | tee bench/out/index_scaling.md
