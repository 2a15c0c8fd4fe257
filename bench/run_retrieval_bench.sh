#!/usr/bin/env bash
# First retrieval benchmark (bench/RESULTS.md): builds the default cache and
# its index if needed, then queries with degraded renders of the held-out
# catalogs' models at real Pix3D poses, index against --exact.
#   bash bench/run_retrieval_bench.sh [QUERIES_PER_LEVEL] [SEED]
set -euo pipefail
cd "$(dirname "$0")/.."
per_level="${1:-15}"
seed="${2:-7}"
bash scripts/setup.sh >/dev/null
mkdir -p bench/out
cache=bench/out/default.dmask
[[ -f $cache ]] || build/cli/dmask precompute --cache "$cache" --jobs 2 >/dev/null
build/cli/dmask index build --cache "$cache" >/dev/null
catalogs=/usr/share/sweethome3d/furniture
build/bench/dmask_retrieval_bench --cache "$cache" \
  --query-library "$catalogs/BlendSwap-CC-BY.sh3f" --query-library "$catalogs/KatorLegaz.sh3f" \
  --pix3d ../shared/pix3d/pix3d_s1_test.json --per-level "$per_level" --seed "$seed" --exact \
  --json-out bench/out/retrieval.json
