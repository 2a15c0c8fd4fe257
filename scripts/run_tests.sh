#!/usr/bin/env bash
# Sets up and runs every test (ctest), then prints the summary: passed,
# skipped (each under its reason) and failed tests. Exits with ctest's status.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
junit="$PWD/build/Testing/junit.xml"
rm -f "$junit"
status=0
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 600 --output-junit "$junit" ||
  status=$?
python3 scripts/test_summary.py "$junit" || status=1
exit "$status"
