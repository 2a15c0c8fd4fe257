"""Compares a `dmask scene label` dataset with the engine's truth, or with
another labelling of the same scenes (the noisy boxes' one).
   python3 bench/labelling_summary.py truth LABELS WALK_ROOT
   python3 bench/labelling_summary.py compare EXACT NOISY [BINS_JSON]"""
import json
import statistics
import sys


def gap(a, b):
    x = abs(a - b) % 360.0
    return min(x, 360.0 - x)


def percentile(values, q):
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))] if values else float("nan")


def records(folder):
    return json.load(open(folder + "/pix3d.json"))


def truth(labels, walk):
    views = {}
    for record in records(labels):
        key = record["scene"]
        if key not in views:
            scene = json.load(open(f"{walk}/scenes/{key}/scene.json"))
            views[key] = {(v["image"] + ".jpg", o["object"]): o
                          for v in scene["views"] for o in v["objects"]}
    clean, all_err = [], []
    for record in records(labels):
        t = views[record["scene"]][(record["source_image"], record["box"])]
        err = max(gap(record["azimuth"], t["azimuth"]), abs(record["elevation"] - t["elevation"]),
                  gap(record["inplane"], t["inplane"]))
        all_err.append(err)
        if not (record["truncated"] or record["occluded"] or record["slightly_occluded"]):
            clean.append(err)
    print(json.dumps({"labelled": len(all_err), "unoccluded_untruncated": len(clean),
                      "max_error_deg_clean": max(clean), "max_error_deg_all": max(all_err)}))


def compare(exact, noisy):
    a = {(r["scene"], r["source_image"], r["box"]): r for r in records(exact)}
    az, el, ip, az_bin, el_bin = [], [], [], 0, 0
    for r in records(noisy):
        e = a.get((r["scene"], r["source_image"], r["box"]))
        if e is None:
            continue
        az.append(gap(r["azimuth"], e["azimuth"]))
        el.append(abs(r["elevation"] - e["elevation"]))
        ip.append(gap(r["inplane"], e["inplane"]))
        az_bin += int(((r["azimuth"] + 20) % 360) // 40) != int(((e["azimuth"] + 20) % 360) // 40)
        el_bin += min(4, max(0, int(r["elevation"] // 20))) != min(4, max(0, int(e["elevation"] // 20)))
    n = len(az)
    out = {"compared": n}
    for name, values in (("azimuth", az), ("elevation", el), ("inplane", ip)):
        out[name] = {"mean": statistics.mean(values), "p90": percentile(values, 0.9),
                     "max": max(values)}
    out["azimuth_bin_changed"] = az_bin / n
    out["elevation_bin_changed"] = el_bin / n
    print(json.dumps(out))


if __name__ == "__main__":
    if sys.argv[1] == "truth":
        truth(sys.argv[2], sys.argv[3])
    else:
        compare(sys.argv[2], sys.argv[3])
