#!/usr/bin/env bash
# Replays the mesh fuzzer's findings (build-fuzz/findings/) through the
# production import path (`dmask render`, isolated importer) and prints what
# each gives: every one must end in a one-line error, none may take the
# process down.
#   bash bench/replay_findings.sh [IMPORT_TIMEOUT_SECONDS]
set -uo pipefail
cd "$(dirname "$0")/.."
timeout_s="${1:-20}"
formats=(obj ply stl off gltf glb fbx dae 3ds)
work=$(mktemp -d)
for finding in build-fuzz/findings/mesh_import_fuzzer-*; do
  [[ -f $finding ]] || continue
  index=$(( $(head -c1 "$finding" | od -An -tu1) % ${#formats[@]} ))
  mesh="$work/$(basename "$finding").${formats[$index]}"
  tail -c +2 "$finding" > "$mesh"
  message=$(build/cli/dmask render "$mesh" --out "$work/out" --import-timeout "$timeout_s" 2>&1)
  echo "exit $? $(basename "$finding") (${formats[$index]}): ${message//$work\//}"
done
rm -rf "$work"
