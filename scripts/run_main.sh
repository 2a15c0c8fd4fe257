#!/usr/bin/env bash
# The main job: set up, precompute the D-mask cache of the default library
# (the Pix3D-category models of the SweetHome3D catalogs), verify it, and write
# a contact sheet and a JSON summary into out/, and build its retrieval index.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
mkdir -p out
dmask=build/cli/dmask
"$dmask" precompute --cache out/default.dmask --json > out/precompute.json
"$dmask" verify --cache out/default.dmask --json > out/verify.json
"$dmask" sheet --cache out/default.dmask --model 'Scopia#kids_desk_chair' --out out/sheet.png --json > out/sheet.json
"$dmask" info --cache out/default.dmask --json > out/info.json
"$dmask" index build --cache out/default.dmask --json > out/index.json
/usr/bin/python3 - <<'PY'
import json
summary = {name: json.load(open(f"out/{name}.json")) for name in ("precompute", "verify", "info", "sheet", "index")}
summary["precompute"].pop("left_out")  # long; `dmask precompute --list-left-out` shows it
json.dump(summary, open("out/summary.json", "w"), indent=2)
p = summary["precompute"]
print(f"out/default.dmask: {p['models']} models ({p['rendered']} rendered, {p['reused']} reused, "
      f"{len(p['skipped'])} skipped) in {p['seconds']:.1f} s; verified: {summary['verify']['ok']}")
i = summary["index"]
print(f"retrieval index: {i['index']} ({i['masks']} masks, {i['seconds']:.1f} s)")
print("contact sheet: out/sheet.png; summary: out/summary.json")
PY
