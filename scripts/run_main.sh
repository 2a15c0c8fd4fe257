#!/usr/bin/env bash
# The main job, the whole pipeline on the default library (the Pix3D-category
# models of the SweetHome3D catalogs): set up; precompute, verify and picture
# the D-mask cache; build its retrieval index; serve it with the shipped pose
# model (models/pose); send a pose query (a synthetic photograph of one of the
# library's chairs with its detector-style mask); picture the answer. All in
# out/, with a JSON summary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh dmask dmask-client  # only what the job runs, not the tests and benchmarks
mkdir -p out
dmask=build/cli/dmask
start=$(date +%s)
"$dmask" precompute --cache out/default.dmask --json > out/precompute.json
"$dmask" verify --cache out/default.dmask --json > out/verify.json
"$dmask" sheet --cache out/default.dmask --model 'Scopia#kids_desk_chair' --out out/sheet.png --json > out/sheet.json
"$dmask" info --cache out/default.dmask --json > out/info.json
"$dmask" index build --cache out/default.dmask --json > out/index.json

# The pose query: a photograph rendered from the library, so its true pose is known.
rm -rf out/query
"$dmask" synth --library /usr/share/sweethome3d/furniture/Scopia.sh3f --category chair \
  --out out/query --images 2 --seed 11 --jobs 2 --json >out/synth.json
read -r image mask box < <(/usr/bin/python3 -c '
import json
sample = json.load(open("out/query/pix3d.json"))[0]
x0, y0, x1, y1 = sample["bbox"]
print("out/query/" + sample["img"], "out/query/" + sample["predicted_mask"], f"{x0},{y0},{x1 - x0},{y1 - y0}")')

"$dmask" serve --cache out/default.dmask --model models/pose --listen 127.0.0.1:0 \
  >out/serve.log 2>out/serve.err &
server=$!
trap 'kill "$server" 2>/dev/null || true' EXIT
address=""
for _ in $(seq 1 600); do
  address=$(sed -n 's/^listening on //p' out/serve.log)
  [[ -n "$address" ]] && break
  kill -0 "$server" 2>/dev/null || { cat out/serve.err >&2; exit 1; }
  sleep 0.1
done
[[ -n "$address" ]] || { echo "run_main: the server did not start (out/serve.err)" >&2; exit 1; }
build/client/dmask-client --server "$address" --json pose --image "$image" --mask "$mask" \
  --box "$box" --category chair --refine --picture out/pose.png >out/pose.json
kill -TERM "$server" && wait "$server" || true
trap - EXIT
echo "{\"seconds\": $(($(date +%s) - start))}" >out/time.json

/usr/bin/python3 - <<'PY'
import json
summary = {name: json.load(open(f"out/{name}.json")) for name in ("precompute", "verify", "info", "sheet", "index", "pose")}
truth = json.load(open("out/query/pix3d.json"))[0]
summary["pose"]["truth"] = {key: truth[key] for key in ("img", "source_model", "azimuth", "elevation", "inplane")}
summary["precompute"].pop("left_out")  # long; `dmask precompute --list-left-out` shows it
summary["seconds"] = json.load(open("out/time.json"))["seconds"]
json.dump(summary, open("out/summary.json", "w"), indent=2)
p = summary["precompute"]
print(f"out/default.dmask: {p['models']} models ({p['rendered']} rendered, {p['reused']} reused, "
      f"{len(p['skipped'])} skipped) in {p['seconds']:.1f} s; verified: {summary['verify']['ok']}")
i = summary["index"]
print(f"retrieval index: {i['index']} ({i['masks']} masks, {i['seconds']:.1f} s)")
pose, true = summary["pose"], summary["pose"]["truth"]
refined = pose["refined"]
print(f"pose of {true['img']} ({true['source_model']}): azimuth {pose['azimuth_deg']:.0f}° (bin), "
      f"{refined['azimuth_deg']:.1f}° refined, true {true['azimuth']:.1f}°; elevation "
      f"{pose['elevation_deg']:.0f}° (bin), {refined['elevation_deg']:.1f}° refined, true "
      f"{true['elevation']:.1f}°; CAD {pose['cad_id']}")
print(f"contact sheet: out/sheet.png; pose picture: out/pose.png; summary: out/summary.json "
      f"({summary['seconds']} s after setup)")
PY
