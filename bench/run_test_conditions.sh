#!/usr/bin/env bash
# The test suite under the conditions a fresh machine of this kind can have
# (bench/RESULTS.md, "Tests on any machine"). As root: it switches the BLAS
# alternative and puts it back as scripts/setup.sh sets it.
#   bash bench/run_test_conditions.sh suite        the whole suite (ctest) under each condition
#   bash bench/run_test_conditions.sh seeds [N]    the tests that train a network, seeds 1..N
#                                                  (default 10) under three kernel conditions:
#                                                  the figures they assert on, min / median / max
#   bash bench/run_test_conditions.sh summary      the tables (Markdown) from what has run
# Conditions differ in what decides how floating point rounds (the BLAS build, the kernels
# OpenBLAS, oneDNN and ATen pick for the CPU, thread counts) and in the machine's load. Results
# go to bench/out/test_conditions/; a condition or seed already there is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-suite}"
out=bench/out/test_conditions
mkdir -p "$out"
multiarch=$(gcc -print-multiarch)

if [[ "$mode" == summary ]]; then
  exec python3 bench/test_conditions_summary.py "$out"
fi
bash scripts/setup.sh >/dev/null
if ! dpkg-query -W -f='${Status}' libopenblas0-pthread 2>/dev/null | grep -q "install ok installed"; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    libopenblas0-pthread >/dev/null
fi

use_blas() {  # openmp | pthread: the libblas.so.3 and liblapack.so.3 alternatives
  for library in libblas.so.3 liblapack.so.3; do
    update-alternatives --set "$library-$multiarch" "/usr/lib/$multiarch/openblas-$1/$library" \
      >/dev/null
  done
}
load_pids=()
start_load() {  # one busy process per core
  for _ in $(seq "$(nproc)"); do
    (while :; do :; done) &
    load_pids+=($!)
  done
}
stop_load() {
  if ((${#load_pids[@]} > 0)); then kill "${load_pids[@]}" 2>/dev/null || true; fi
  load_pids=()
}
trap 'stop_load; use_blas openmp' EXIT

# name|blas|load|command prefix (environment, CPU set)|ctest jobs
conditions=(
  "default|openmp|no||2"
  "OPENBLAS_CORETYPE=Sandybridge OPENBLAS_L2_SIZE=262144|openmp|no|env OPENBLAS_CORETYPE=Sandybridge OPENBLAS_L2_SIZE=262144|2"
  "OPENBLAS_CORETYPE=Nehalem OPENBLAS_L2_SIZE=1048576|openmp|no|env OPENBLAS_CORETYPE=Nehalem OPENBLAS_L2_SIZE=1048576|2"
  "SSE-only kernels (OpenBLAS Prescott, ATen default, oneDNN SSE4.1)|openmp|no|env OPENBLAS_CORETYPE=Prescott ATEN_CPU_CAPABILITY=default DNNL_MAX_CPU_ISA=SSE41|2"
  "one thread (OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1)|openmp|no|env OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1|2"
  "one core (taskset -c 0, ctest -j1)|openmp|no|taskset -c 0|1"
  "under load|openmp|yes||2"
  "pthread BLAS|pthread|no||2"
  "pthread BLAS, OPENBLAS_CORETYPE=Sandybridge|pthread|no|env OPENBLAS_CORETYPE=Sandybridge|2"
  "pthread BLAS, under load|pthread|yes||2"
)

slug() { echo "$1" | tr -c 'A-Za-z0-9\n' '_' | cut -c1-60; }

if [[ "$mode" == suite ]]; then
  for condition in "${conditions[@]}"; do
    IFS='|' read -r name blas load prefix jobs <<<"$condition"
    result="$out/suite-$(slug "$name")"
    [[ -f "$result.json" ]] && continue
    echo "suite: $name" >&2
    use_blas "$blas"
    [[ "$load" == yes ]] && start_load
    start=$(date +%s)
    status=0
    # shellcheck disable=SC2086  # the prefix is words
    DMASK_REQUIRE_SHARED_DATA=1 $prefix ctest --test-dir build -j"$jobs" --timeout 600 \
      --output-junit "$PWD/$result.xml" >"$result.log" 2>&1 || status=$?
    seconds=$(($(date +%s) - start))
    stop_load
    summary=$(python3 scripts/test_summary.py "$result.xml" | head -1)
    printf '{"condition": "%s", "blas": "%s", "load": "%s", "ctest_status": %d, "seconds": %d, "summary": "%s"}\n' \
      "$name" "$blas" "$load" "$status" "$seconds" "$summary" >"$result.json"
    echo "  $summary, ${seconds} s" >&2
  done
elif [[ "$mode" == seeds ]]; then
  seeds="${2:-10}"
  # binary|filter: the tests that train a network
  trained=(
    "build/tests/posenet/stage1_test|Stage1Test.*"
    "build/tests/posenet/stage2_test|Stage2Test.*"
    "build/tests/midlevel/own_encoder_test|OwnEncoderTest.*:ProxyEvalTest.*"
    "build/tests/server/pose_server_test|PoseServerTest.*"
  )
  for condition in "default|openmp|" \
    "SSE-only kernels (OpenBLAS Prescott, ATen default, oneDNN SSE4.1)|openmp|env OPENBLAS_CORETYPE=Prescott ATEN_CPU_CAPABILITY=default DNNL_MAX_CPU_ISA=SSE41" \
    "pthread BLAS|pthread|"; do
    IFS='|' read -r name blas prefix <<<"$condition"
    dir="$out/seeds-$(slug "$name")"
    mkdir -p "$dir"
    echo "$name" >"$dir/condition"
    use_blas "$blas"
    for seed in $(seq "$seeds"); do
      for test in "${trained[@]}"; do
        IFS='|' read -r binary filter <<<"$test"
        report="$dir/$(basename "$binary")-$seed.json"
        [[ -f "$report" ]] && continue
        echo "seeds: $name, seed $seed, $(basename "$binary")" >&2
        # shellcheck disable=SC2086
        DMASK_TEST_SEED=$seed $prefix "$binary" --gtest_filter="$filter" \
          --gtest_output="json:$report.part" >"$report.log" 2>&1 || true
        if [[ -f "$report.part" ]]; then
          mv "$report.part" "$report"
        else  # it crashed before writing its report
          echo '{"crashed": true}' >"$report"
        fi
      done
    done
  done
else
  echo "usage: bash bench/run_test_conditions.sh suite | seeds [N] | summary" >&2
  exit 2
fi
python3 bench/test_conditions_summary.py "$out"
