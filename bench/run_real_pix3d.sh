#!/bin/bash
# Real Pix3D, end to end (issue 17; not part of the tests, the data stay outside the repo):
#   bash bench/run_real_pix3d.sh PIX3D_ROOT [PHOTOS_ROOT]
# PIX3D_ROOT holds Pix3D's mask/ and model/ (docs/datasets.md says how to assemble it from the
# public sources); PHOTOS_ROOT, optionally, the three public photographs with their pix3d.json,
# masks and models. Writes bench/out/real_pix3d/: two D-mask caches of the root, the spec's 9 x 5
# grid (pix3d.dmask, for the two-stage model) and the finer grid that retrieval and the pose
# from a mask use (pix3d_24x10.dmask; AZIMUTH_BINS and ELEVATION_BINS change it, 9 and 5 reuse
# the first), with their indexes, and the fine rerank's three caches (72 x 20 views at 64 x 64,
# from 2.5, 1.8 and 5 radii: pix3d_fine_d2.5.dmask, ...); one JSON line per S1-test
# sample (samples.jsonl: the geometry check, retrieval by the index, by the index with the view
# prior and its best models reranked on the fine caches, by the descriptor's order alone and by
# the IoU baseline, the
# pose from the mask with the annotated and the retrieved model, with the view prior of the
# even-numbered samples' cameras, cameras_even.tsv),
# tables.md (bench/real_pix3d_summary.py), and for the photographs their answers through
# EstimatePose (two-stage, shipped models/pose) and dmask pose (mask alone), with pictures in
# docs/images/real_pix3d_*.png. EXACT=1 adds the exact template matching (slow: about 0.3 s a
# query) on every sample. For the photographs alone (two caches and the view prior, minutes):
# PHOTOS_ONLY=1 skips the fine caches and the S1-test samples; POSE_MODEL (default models/pose)
# names another two-stage model, PHOTOS_OUT (default bench/out/real_pix3d) and PICTURES (default
# docs/images) where its answers and pictures go, NO_MIRROR=1 serves it with --no-mirror (stage 1
# from each crop alone), e.g. the models of another commit:
#   git archive 8969eea models | tar -x -C /tmp/before
#   PHOTOS_ONLY=1 POSE_MODEL=/tmp/before/models/pose PHOTOS_OUT=bench/out/real_pix3d/before \
#     PICTURES=bench/out/real_pix3d/before bash bench/run_real_pix3d.sh ROOT PHOTOS_ROOT
set -euo pipefail
cd "$(dirname "$0")/.."
root=${1:?usage: bench/run_real_pix3d.sh PIX3D_ROOT [PHOTOS_ROOT]}
photos=${2:-}
annotations=${ANNOTATIONS:-../shared/pix3d/pix3d_s1_test.json}
out=bench/out/real_pix3d
dmask=build/cli/dmask
azimuth_bins=${AZIMUTH_BINS:-24}
elevation_bins=${ELEVATION_BINS:-10}
photos_only=${PHOTOS_ONLY:-0}
pose_model=${POSE_MODEL:-models/pose}
photos_out=${PHOTOS_OUT:-$out}
pictures=${PICTURES:-docs/images}
serve_flags=()
[[ ${NO_MIRROR:-0} == 1 ]] && serve_flags+=(--no-mirror)
if [[ $photos_only != 0 && -z $photos ]]; then
  echo "run_real_pix3d: PHOTOS_ONLY=1 needs PHOTOS_ROOT" >&2
  exit 1
fi
mkdir -p "$out" "$photos_out" "$pictures"
for binary in "$dmask" build/client/dmask-client build/bench/dmask_real_pix3d_bench; do
  [[ -x $binary ]] || { echo "run_real_pix3d: build first ($binary is missing)" >&2; exit 1; }
done

"$dmask" precompute "$root" --cache "$out/pix3d.dmask" --json >"$out/precompute.json"
"$dmask" index build --cache "$out/pix3d.dmask" --json >"$out/index.json"
cache=$out/pix3d.dmask
if [[ $azimuth_bins != 9 || $elevation_bins != 5 ]]; then
  cache=$out/pix3d_${azimuth_bins}x${elevation_bins}.dmask
  "$dmask" precompute "$root" --cache "$cache" --azimuth-bins "$azimuth_bins" \
    --elevation-bins "$elevation_bins" --json >"$out/precompute_${azimuth_bins}x${elevation_bins}.json"
  "$dmask" index build --cache "$cache" --json >"$out/index_${azimuth_bins}x${elevation_bins}.json"
fi
# The view prior of the mask-alone pose: the cameras of the tuning half only, so the report
# half (odd image numbers) is judged by a prior that never saw it.
"$dmask" dataset stats "$annotations" --split even --cameras-out "$out/cameras_even.tsv" >/dev/null
if [[ $photos_only == 0 ]]; then
  # The fine rerank's D-masks (index/fine_rerank.h): the same models on a denser grid, from the
  # cache's distance (first: its views are the ones scanned whole), nearer and twice as far.
  fine=""
  for distance in 2.5 1.8 5; do
    "$dmask" precompute "$root" --cache "$out/pix3d_fine_d$distance.dmask" --azimuth-bins 72 \
      --elevation-bins 20 --size 64 --distance "$distance" --json >"$out/precompute_fine_d$distance.json"
    fine=${fine:+$fine,}$out/pix3d_fine_d$distance.dmask
  done
  exact=--no-exact
  [[ ${EXACT:-0} == 1 ]] && exact=
  /usr/bin/time -f "%e s, %M KiB" -o "$out/bench.time" build/bench/dmask_real_pix3d_bench \
    --root "$root" --annotations "$annotations" --cache "$cache" --view-prior "$out/cameras_even.tsv" \
    --fine-cache "$fine" --out "$out/samples.jsonl" --threads "$(nproc)" --timed 2480 $exact \
    >"$out/summary.json"
  python3 bench/real_pix3d_summary.py "$out/samples.jsonl" "$out/summary.json" | tee "$out/tables.md"
fi

[[ -n $photos ]] || exit 0
# The photographs: the two-stage model over gRPC, and the mask alone.
"$dmask" serve --cache "$out/pix3d.dmask" --model "$pose_model" "${serve_flags[@]}" --listen 127.0.0.1:0 \
  >"$photos_out/serve.log" 2>"$photos_out/serve.err" &
server=$!
trap 'kill "$server" 2>/dev/null || true' EXIT
address=""
for _ in $(seq 1 600); do
  address=$(sed -n 's/^listening on //p' "$photos_out/serve.log")
  [[ -n $address ]] && break
  kill -0 "$server" 2>/dev/null || { cat "$photos_out/serve.err" >&2; exit 1; }
  sleep 0.1
done
[[ -n $address ]] || { echo "run_real_pix3d: the server did not start" >&2; exit 1; }
build/bench/dmask_real_pix3d_bench --root "$photos" --annotations "$photos/pix3d.json" \
  --cache "$cache" --view-prior "$out/cameras_even.tsv" --out "$photos_out/photos.jsonl" --threads 1 \
  --timed 0 >/dev/null
python3 - "$photos" <<'PY' >"$photos_out/photos.list"
import json, sys
for record in json.load(open(sys.argv[1] + "/pix3d.json")):
    x0, y0, x1, y1 = record["bbox"]
    print(record["img"], record["mask"], record["category"], f"{x0},{y0},{x1 - x0},{y1 - y0}")
PY
while read -r image mask category box; do
  name=$(basename "$image" .png)
  build/client/dmask-client --server "$address" --json pose --image "$photos/$image" \
    --mask "$photos/$mask" --box "$box" --category "$category" --refine \
    --picture "$pictures/real_pix3d_${category}_${name}.png" >"$photos_out/photo_${category}_${name}.json"
  "$dmask" pose --cache "$cache" --mask "$photos/$mask" --category "$category" \
    --refine --view-prior "$out/cameras_even.tsv" --json >"$photos_out/photo_${category}_${name}.mask.json"
done <"$photos_out/photos.list"
kill -TERM "$server" && wait "$server" || true
trap - EXIT
python3 - "$photos_out" <<'PY' | tee "$photos_out/photos.md"
import json, os, sys
out = sys.argv[1]
truth = {os.path.basename(s["mask"]): s for s in map(json.loads, open(out + "/photos.jsonl"))}
print("| photograph | truth az / el / in-plane | stage 1 bins (az, el) | two-stage bins (az, el) | "
      "two-stage refined | mask alone: CAD | mask alone: refined |")
print("|---|---|---|---|---|---|---|")
for line in open(out + "/photos.list"):
    image, mask, category, _ = line.split()
    name = os.path.basename(image)[:-4]
    two = json.load(open(f"{out}/photo_{category}_{name}.json"))
    alone = json.load(open(f"{out}/photo_{category}_{name}.mask.json"))
    t = truth[os.path.basename(mask)]["truth"]
    r = two.get("refined", {})
    a = alone["refined"]
    # Stage 1's answer: its most probable azimuth bin (candidates, best first; bin k's centre is
    # k bin widths from 0) and its elevation, which stage 2 keeps.
    stage1_azimuth = 360 / len(two["azimuth_probabilities"]) * two["candidates"][0]["azimuth_bin"]
    print(f"| {image} | {t['azimuth_deg']:.1f} / {t['elevation_deg']:.1f} / {t['inplane_deg']:.1f} | "
          f"{stage1_azimuth:.0f}, {two['elevation_deg']:.0f} | "
          f"{two['azimuth_deg']:.0f}, {two['elevation_deg']:.0f} | "
          f"{r.get('azimuth_deg', float('nan')):.1f} / {r.get('elevation_deg', float('nan')):.1f} / "
          f"{r.get('inplane_deg', float('nan')):.1f} | {alone['cad_id']} | "
          f"{a['azimuth_deg']:.1f} / {a['elevation_deg']:.1f} / {a['inplane_deg']:.1f} |")
PY
