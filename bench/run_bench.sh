#!/usr/bin/env bash
# Renderer and precompute benchmarks; writes JSON into bench/out/ and prints
# a summary. Figures and how to read them: bench/RESULTS.md.
#   bash bench/run_bench.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --bench
out=bench/out
mkdir -p "$out"
catalogs=/usr/share/sweethome3d/furniture
# Libraries nothing was tuned on (see bench/RESULTS.md).
# (Reallusion holds people only: no Pix3D-category model.)
held_out=("$catalogs/BlendSwap-CC-BY.sh3f" "$catalogs/KatorLegaz.sh3f")
tuning=("$catalogs/Scopia.sh3f" "$catalogs/BlendSwap-CC-0.sh3f")

echo "== one model: Scopia#kids_desk_chair, renderer vs bare Embree loop vs Open3D (same rays)"
build/bench/dmask_render_bench --library "$catalogs/Scopia.sh3f" --model 'Scopia#kids_desk_chair' \
  --repeats 15 --out-rays "$out/kids_desk_chair.rays" > "$out/kids_desk_chair.json"
/usr/bin/python3 bench/open3d_raycast.py "$out/kids_desk_chair.rays" > "$out/kids_desk_chair_open3d.json"
rm -f "$out/kids_desk_chair.rays" "$out/kids_desk_chair.rays.mesh"

echo "== whole libraries, rendering only (models loaded first), 2 threads"
build/bench/dmask_render_bench $(printf -- '--library %s ' "${tuning[@]}") --threads 2 > "$out/render_tuning.json"
build/bench/dmask_render_bench $(printf -- '--library %s ' "${held_out[@]}") --threads 2 > "$out/render_held_out.json"

echo "== end-to-end precompute of all five catalogs, 2 jobs, fresh cache"
rm -f "$out/default.dmask" "$out/default.dmask.partial"
/usr/bin/time -v build/cli/dmask precompute --cache "$out/default.dmask" --jobs 2 --json \
  > "$out/precompute.json" 2> "$out/precompute.time"
build/cli/dmask verify --cache "$out/default.dmask" > /dev/null
rm -f "$out/default.dmask"

/usr/bin/python3 - "$out" <<'PY'
import json, re, sys
out = sys.argv[1]
chair = json.load(open(f"{out}/kids_desk_chair.json"))
o3d = json.load(open(f"{out}/kids_desk_chair_open3d.json"))
st, mt = chair["single_thread"], chair["all_cores"]
print(f"kids_desk_chair: {chair['triangles']} triangles, {chair['rays']} rays for {chair['masks']} masks")
print(f"  1 thread : {st['masks_per_second']:.0f} masks/s, {st['rays_per_second']/1e6:.1f} M rays/s; "
      f"bare 8-wide loop {st['bare_loop_rays_per_second']/1e6:.1f} M rays/s (renderer/bare = {st['render_vs_bare_loop']:.3f}), "
      f"bare 16-wide loop {st['bare_loop_16_wide_rays_per_second']/1e6:.1f} M rays/s")
print(f"  {mt['threads']} threads: {mt['masks_per_second']:.0f} masks/s, {mt['rays_per_second']/1e6:.1f} M rays/s")
print(f"  Open3D's method (rtcOccluded1M / rtcIntersect1M streams, 1 thread, working mask): "
      f"{st['open3d_method_occluded_rays_per_second']/1e6:.1f} / {st['open3d_method_intersect_rays_per_second']/1e6:.1f} M rays/s; "
      f"dmask 1 thread / that = {st['rays_per_second']/st['open3d_method_occluded_rays_per_second']:.2f} / "
      f"{st['rays_per_second']/st['open3d_method_intersect_rays_per_second']:.2f}; hits {st['open3d_method_hits']}, "
      f"with Open3D's ray.mask = 0: {st['open3d_method_hits_with_mask_0']}")
occ = o3d["test_occlusions"]
print(f"  Open3D {o3d['open3d_version']} test_occlusions: {occ['rays_per_second']/1e6:.1f} M rays/s, "
      f"hits {o3d['hits']} (dmask: {chair['hits']}); dmask/Open3D = {mt['rays_per_second']/occ['rays_per_second']:.2f}")
for name in ("tuning", "held_out"):
    r = json.load(open(f"{out}/render_{name}.json"))
    print(f"{name}: {r['models']} models, {r['masks_per_second']:.0f} masks/s, {r['rays_per_second']/1e6:.1f} M rays/s")
p = json.load(open(f"{out}/precompute.json"))
rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", open(f"{out}/precompute.time").read())
print(f"precompute: {p['models']} models in {p['seconds']:.1f} s (load {p['load_seconds']:.1f}, bvh "
      f"{p['bvh_seconds']:.1f}, trace {p['trace_seconds']:.1f} s summed over 2 workers); peak RSS "
      f"{int(rss.group(1))//1024} MiB (importers {p['importer_peak_rss_bytes']>>20} MiB)")
PY
