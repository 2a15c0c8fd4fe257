#!/usr/bin/env bash
# Retrieval benchmark (bench/RESULTS.md): builds the default cache if needed,
# then queries with degraded renders at real Pix3D poses; every method (exact,
# the index, FAISS) on the same queries.
#   bash bench/run_retrieval_bench.sh [QUERIES_PER_LEVEL] [SEED]
#       held-out catalogs (BlendSwap-CC-BY, KatorLegaz): the reported figures
#   bash bench/run_retrieval_bench.sh study [QUERIES_PER_LEVEL] [SEED]
#       tuning catalogs (Scopia, BlendSwap-CC-0) with the descriptor study
#       that chose the defaults
set -euo pipefail
cd "$(dirname "$0")/.."
mode=held-out
if [[ ${1:-} == study ]]; then
  mode=study
  shift
fi
per_level="${1:-300}"
seed="${2:-7}"
bash scripts/setup.sh >/dev/null
mkdir -p bench/out
cache=bench/out/default.dmask
[[ -f $cache ]] || build/cli/dmask precompute --cache "$cache" --jobs 2 >/dev/null
catalogs=/usr/share/sweethome3d/furniture
if [[ $mode == study ]]; then
  build/bench/dmask_retrieval_bench --cache "$cache" \
    --query-library "$catalogs/Scopia.sh3f" --query-library "$catalogs/BlendSwap-CC-0.sh3f" \
    --pix3d ../shared/pix3d/pix3d_s1_test.json --per-level "$per_level" --seed "$seed" --study \
    --json-out bench/out/retrieval_study.json | tee bench/out/retrieval_study.md
else
  build/bench/dmask_retrieval_bench --cache "$cache" \
    --query-library "$catalogs/BlendSwap-CC-BY.sh3f" --query-library "$catalogs/KatorLegaz.sh3f" \
    --pix3d ../shared/pix3d/pix3d_s1_test.json --per-level "$per_level" --seed "$seed" \
    --json-out bench/out/retrieval.json --sheet-out docs/images/retrieval_held_out.png |
    tee bench/out/retrieval.md
fi
