#!/usr/bin/env python3
"""How much weight the view prior gets (pose/view_prior.h, MaskPoseOptions::prior_weight).

Reads a dmask_real_pix3d_bench report of the tuning split, run with a view prior so that each
start's symmetric turns were scored (--view-prior TSV; the weight does not change what is
recorded), and chooses again among the recorded starts and candidate models for each weight and
start margin, as pose/refine.cc ChooseRefined and pose/mask_pose.cc do. The prior of a sample is
built from the other samples of the file (leave one out), with ViewPriorOptions' defaults, so no
sample judges a prior that counted it.

  python3 bench/view_prior_study.py even.jsonl [--weights 0,0.005,...] [--margins 0.05,...]

Prints, per setting: the chosen model's instance top-1, the chosen pose's azimuth within 30 degrees
of the truth, and both as means over categories.
"""
import argparse
import collections
import json
import math

AZIMUTH_STEP, ELEVATION_STEP, PSEUDO = 15.0, 10.0, 1.0  # ViewPriorOptions' defaults
AZIMUTH_BINS, ELEVATION_BINS = int(360 / AZIMUTH_STEP), int(180 / ELEVATION_STEP)


def bins(azimuth, elevation):
    a = min(max(int(math.floor((azimuth % 360) / AZIMUTH_STEP)), 0), AZIMUTH_BINS - 1)
    e = min(max(int(math.floor((elevation + 90) / ELEVATION_STEP)), 0), ELEVATION_BINS - 1)
    return a, e


class Prior:
    def __init__(self, rows):
        self.azimuth = collections.defaultdict(lambda: [0] * AZIMUTH_BINS)
        self.elevation = collections.defaultdict(lambda: [0] * ELEVATION_BINS)
        self.count = collections.Counter()
        for category, azimuth, elevation in rows:
            self.add(category, azimuth, elevation, 1)

    def add(self, category, azimuth, elevation, sign):
        a, e = bins(azimuth, elevation)
        self.azimuth[category][a] += sign
        self.elevation[category][e] += sign
        self.count[category] += sign

    def log_ratio(self, category, azimuth, elevation):
        if self.count[category] <= 0:
            return 0.0
        a, e = bins(azimuth, elevation)
        n = self.count[category]
        return (math.log((self.azimuth[category][a] + PSEUDO) / (n + AZIMUTH_BINS * PSEUDO) * AZIMUTH_BINS) +
                math.log((self.elevation[category][e] + PSEUDO) / (n + ELEVATION_BINS * PSEUDO) * ELEVATION_BINS))


def choose(starts, fit, margin, turns=True):
    kept, kept_fit = None, None
    for start in starts:
        best, best_fit = start, fit(start)
        for turned in start["turned"] if turns else []:
            if fit(turned) > best_fit:
                best, best_fit = turned, fit(turned)
        if kept is None or best_fit > kept_fit + margin:
            kept, kept_fit = best, best_fit
    return kept, kept_fit


def azimuth_error(a, b):
    return abs((a - b + 180) % 360 - 180)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("report")
    parser.add_argument("--weights", default="0,0.002,0.005,0.01,0.02,0.03,0.05,0.1")
    parser.add_argument("--margins", default="0,0.02,0.05")
    parser.add_argument("--no-turns", action="store_true",
                        help="leave the symmetric turns out (as without a prior)")
    args = parser.parse_args()
    rows = [json.loads(line) for line in open(args.report)]
    rows = [r for r in rows if "pose_retrieved" in r]
    prior = Prior((r["category"], r["truth"]["azimuth_deg"], r["truth"]["elevation_deg"]) for r in rows)
    print(f"{len(rows)} samples")
    print("| weight | margin | top-1 (mean / all) | azimuth within 30° (mean / all) |")
    print("|---|---|---|---|")
    for margin in [float(m) for m in args.margins.split(",")]:
        for weight in [float(w) for w in args.weights.split(",")]:
            per = collections.defaultdict(lambda: [0, 0, 0])
            for r in rows:
                truth = r["truth"]
                prior.add(r["category"], truth["azimuth_deg"], truth["elevation_deg"], -1)
                pose = r["pose_retrieved"]
                candidates = pose.get("ranked") or [{"instance": pose["instance"], "starts": pose["refined_starts"]}]
                fit = lambda p: p["iou"] + weight * prior.log_ratio(r["category"], p["azimuth_deg"], p["elevation_deg"])
                best = None
                # The candidates in retrieval's order are not recorded; ties are rare with real IoUs.
                for candidate in candidates:
                    chosen, chosen_fit = choose(candidate["starts"], fit, margin, not args.no_turns)
                    if best is None or chosen_fit > best[0]:
                        best = (chosen_fit, candidate["instance"], chosen)
                prior.add(r["category"], truth["azimuth_deg"], truth["elevation_deg"], 1)
                cell = per[r["category"]]
                cell[0] += 1
                cell[1] += best[1] == r["instance"]
                cell[2] += azimuth_error(best[2]["azimuth_deg"], truth["azimuth_deg"]) < 30
            total = sum(c[0] for c in per.values())
            mean = lambda k: 100 * sum(c[k] / c[0] for c in per.values()) / len(per)
            share = lambda k: 100 * sum(c[k] for c in per.values()) / total
            print(f"| {weight:g} | {margin:g} | {mean(1):.1f} / {share(1):.1f} | {mean(2):.1f} / {share(2):.1f} |")


if __name__ == "__main__":
    main()
