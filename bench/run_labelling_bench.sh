#!/usr/bin/env bash
# The multi-view labelling pipeline on engine scenes (bench/RESULTS.md
# "Multi-view labelling"): two rooms walked at 640x480 (grid 0.3 m, 12
# headings), fused, labelled from their true boxes (checked against the
# engine's truth) and from boxes with an annotator's noise (±2 cm centre,
# ±2° yaw, ±3 % size), with times and peak memory; the contact sheet of the
# exact labels is docs/images/labelling_sheet.png.
#   bash bench/run_labelling_bench.sh [DOMAIN]   (pix3d or active-vision)
# The transfer set (issue 20, item 5): six rooms of the catalogs never tuned on
# (BlendSwap-CC-BY, KatorLegaz) in the active-vision look, labelled from their
# boxes into bench/out/labelling-transfer/walk-transfer, which
# `bash bench/run_pose_bench.sh walk DIR` evaluates:
#   bash bench/run_labelling_bench.sh transfer
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
domain=${1:-pix3d}
catalogs=/usr/share/sweethome3d/furniture
dmask=build/cli/dmask
if [[ "$domain" == transfer ]]; then
  scratch=bench/out/labelling-transfer
  mkdir -p "$scratch"
  "$dmask" scene walk --library "$catalogs/BlendSwap-CC-BY.sh3f" \
    --library "$catalogs/KatorLegaz.sh3f" --out "$scratch/walk" --scenes 6 \
    --domain active-vision --seed 4 --jobs 2 --json >"$scratch/walk.json"
  scenes=()
  for scene in "$scratch"/walk/scenes/*/; do
    scene=${scene%/}
    scenes+=(--boxes "$scene/labels/scene.json" --poses "$scene/sparse" --name "$(basename "$scene")")
  done
  rm -rf "$scratch/walk-transfer"
  "$dmask" scene label "${scenes[@]}" --out "$scratch/walk-transfer" --jobs 2 \
    --sheet "$scratch/walk-transfer.png" --json >"$scratch/label.json"
  /usr/bin/python3 - "$scratch" <<'PY'
import collections, json, sys
root = sys.argv[1]
walk, label = json.load(open(f"{root}/walk.json")), json.load(open(f"{root}/label.json"))
records = json.load(open(f"{root}/walk-transfer/pix3d.json"))
print(f"walk: {walk['scenes']} scenes, {walk['images']} images, {walk['object_views']} object views "
      f"in {walk['seconds']:.0f} s; labelled {label['labelled']} of {label['pairs']} pairs, "
      f"skipped {label['skipped']}")
print("per category:", dict(sorted(collections.Counter(r["category"] for r in records).items())))
PY
  exit 0
fi
scratch=bench/out/labelling-$domain
rm -rf "$scratch"
mkdir -p "$scratch"
"$dmask" scene walk --library "$catalogs/Scopia.sh3f" --library "$catalogs/BlendSwap-CC-0.sh3f" \
  --out "$scratch/walk" --scenes 2 --grid-step 0.3 --domain "$domain" --seed 3 --jobs 2 \
  --json >"$scratch/walk.json"
boxes=() noisy=()
for scene in "$scratch"/walk/scenes/*/; do
  scene=${scene%/}
  /usr/bin/time -f '%e %M' -o "$scene/fuse.time" \
    "$dmask" scene fuse --poses "$scene/sparse" --out "$scene/scene.ply" --jobs 2 --json \
    >"$scene/fuse.json"
  boxes+=(--boxes "$scene/labels/scene.json" --poses "$scene/sparse" --name "$(basename "$scene")")
  /usr/bin/python3 - "$scene/labels/scene.json" "$scene/labels/noisy.json" <<'PY'
import json, random, sys
labels = json.load(open(sys.argv[1]))
rng = random.Random(7)
for box in labels["objects"]:
    for axis in "xyz":
        box["centroid"][axis] += rng.uniform(-0.02, 0.02)
    box["rotations"]["z"] += rng.uniform(-2, 2)
    for side in ("length", "width", "height"):
        box["dimensions"][side] *= 1 + rng.uniform(-0.03, 0.03)
json.dump(labels, open(sys.argv[2], "w"), indent=2)
PY
  noisy+=(--boxes "$scene/labels/noisy.json" --poses "$scene/sparse" --name "$(basename "$scene")")
done
/usr/bin/time -f '%e %M' -o "$scratch/label.time" \
  "$dmask" scene label "${boxes[@]}" --out "$scratch/exact" --jobs 2 --json >"$scratch/label.json"
[[ "$domain" == pix3d ]] && "$dmask" scene label "${boxes[@]}" --out "$scratch/exact" --jobs 2 \
  --sheet docs/images/labelling_sheet.png >/dev/null
"$dmask" scene label "${noisy[@]}" --out "$scratch/noisy" --jobs 2 --json >"$scratch/noisy.json"
/usr/bin/python3 bench/labelling_summary.py truth "$scratch/exact" "$scratch/walk" \
  >"$scratch/truth.json"
/usr/bin/python3 bench/labelling_summary.py compare "$scratch/exact" "$scratch/noisy" \
  >"$scratch/noise.json"
/usr/bin/python3 - "$scratch" <<'PY'
import glob, json, sys
root = sys.argv[1]
walk = json.load(open(f"{root}/walk.json"))
print(f"walk: {walk['scenes']} scenes, {walk['images']} images, {walk['object_views']} object views "
      f"in {walk['seconds']:.1f} s")
for scene in sorted(glob.glob(f"{root}/walk/scenes/*/")):
    fuse = json.load(open(scene + "fuse.json"))
    wall, rss = open(scene + "fuse.time").read().split()
    print(f"fuse {scene.split('/')[-2]}: {fuse['images']} images -> {fuse['points']} points in "
          f"{fuse['seconds']:.1f} s ({wall} s wall), peak RSS {int(rss) / 1024:.0f} MiB")
label = json.load(open(f"{root}/label.json"))
wall, rss = open(f"{root}/label.time").read().split()
print(f"label: {label['pairs']} image-box pairs -> {label['labelled']} labels in "
      f"{label['seconds']:.1f} s ({wall} s wall), peak RSS {int(rss) / 1024:.0f} MiB; "
      f"skipped {label['skipped']}; EPnP strays {label['epnp_deviation_deg']['max']:.2g} deg at most")
print("against the truth:", open(f"{root}/truth.json").read().strip())
print("noisy boxes against exact ones:", open(f"{root}/noise.json").read().strip())
PY
