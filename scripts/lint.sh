#!/usr/bin/env bash
# clang-format check of every C++ file (fast; also a ctest test), and with
# --tidy, clang-tidy over every source file (warnings are errors; minutes).
#   bash scripts/lint.sh [--tidy]
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
clang-format --dry-run -Werror "${files[@]}"
echo "clang-format: ${#files[@]} files clean"
if [[ "${1:-}" == "--tidy" ]]; then
  [[ -f build/compile_commands.json ]] || bash scripts/setup.sh
  mapfile -t sources < <(git ls-files '*.cc' | grep -v '^tests/fuzz/')
  printf '%s\n' "${sources[@]}" | xargs -P "$(nproc)" -n 4 clang-tidy -p build --quiet
  echo "clang-tidy: ${#sources[@]} files clean"
fi
