#!/usr/bin/python3
"""Tables of bench/run_pose_bench.sh's evaluations (bench/out/pose/eval/*.json).

  pose_summary.py OUT            Markdown: per method, mean azimuth / elevation accuracy on the
                                 tuning split (train s2 test) and the report split (heldout s2
                                 test), the per-category table of the report split, and the
                                 low-data, transfer, walk, final, bin-grid, refinement,
                                 encoder-candidate and mirror tables when those runs exist
  pose_summary.py OUT --series   the low-data curves, means over the seeds that ran, as
                                 `dmask plot --series` reads them
"""
import json
import os
import sys

FRACTIONS = [0.1, 0.25, 0.5, 1.0]
# (label, model folder stem, section in its evaluation)
METHODS = [
    ("two-stage (mid-level)", "midlevel", "two_stage"),
    ("stage 1 (mid-level)", "midlevel", "stage1"),
    ("stage 1 (generic: autoencoder features)", "generic", "stage1"),
    ("stage 1 (scratch RGB)", "scratch", "stage1"),
    ("retrieval only", "midlevel", "retrieval"),
    ("two-stage (paper variant)", "paper", "two_stage"),
    ("stage 1 (paper variant)", "paper", "stage1"),
    ("two-stage (before issue 21: the 2026-12-22 models)", "before", "two_stage"),
    ("stage 1 (before issue 21)", "before", "stage1"),
]
SHORT = {"two-stage (mid-level)": "two-stage", "stage 1 (mid-level)": "stage 1 mid-level",
         "stage 1 (generic: autoencoder features)": "stage 1 generic",
         "stage 1 (scratch RGB)": "stage 1 scratch"}


def load(out, model, split):
    path = os.path.join(out, "eval", f"{model}.{split}.json")
    return json.load(open(path)) if os.path.exists(path) else None


def pct(value):
    return f"{100 * value:.2f}"


def model_name(stem, fraction):
    return stem if fraction == 1.0 else f"{stem}-{fraction:g}"


def main_tables(out):
    lines = ["| method | tuning: mean azimuth | mean elevation | report: mean azimuth | "
             "mean elevation | report: all-sample azimuth |", "|---|---|---|---|---|---|"]
    for label, model, section in METHODS:
        tuning, report = load(out, model, "train"), load(out, model, "heldout")
        if not report or section not in report:
            continue
        t = tuning[section] if tuning and section in tuning else None
        r = report[section]
        lines.append(f"| {label} | {pct(t['mean_azimuth']) if t else '–'} | "
                     f"{pct(t['mean_elevation']) if t else '–'} | {pct(r['mean_azimuth'])} | "
                     f"{pct(r['mean_elevation'])} | {pct(r['azimuth'])} |")
    report = load(out, "midlevel", "heldout")
    if report:
        lines += ["", f"two_stage rule: {report.get('two_stage_rule')}; CAD model seen by stage 2: "
                  f"{report.get('cad')}; retrieved CAD = annotated for "
                  f"{pct(report.get('retrieved_cad_agreement', 0))} %", ""]
        for name in ["two_stage_accepted", "two_stage_soft"]:
            if name in report:
                lines.append(f"- {name}: mean azimuth {pct(report[name]['mean_azimuth'])}")
        categories = sorted(report["stage1"]["per_category"])
        present = [method for method in METHODS if load(out, method[1], "heldout")]
        lines += ["", "| category (report split) | samples | " +
                  " | ".join(label for label, _, _ in present) + " |",
                  "|---|---|" + "---|" * len(present)]
        for category in categories:
            cells = []
            for _, model, section in present:
                evaluation = load(out, model, "heldout")
                per = evaluation[section]["per_category"] if evaluation and section in evaluation \
                    else {}
                cells.append(pct(per[category]["azimuth"]) if category in per else "–")
            samples = report["stage1"]["per_category"][category]["samples"]
            lines.append(f"| {category} | {samples} | " + " | ".join(cells) + " |")
    return lines


def seed_runs(out, stem, fraction, more_seeds=range(2, 10)):
    """The evaluations of one model and fraction that ran: seed 1 (lowdata's or main's run),
    then seeds mode's for more_seeds."""
    runs = [load(out, model_name(stem, fraction), "heldout")] + [
        load(out, f"{stem}-{fraction:g}-seed{seed}", "heldout") for seed in more_seeds]
    return [run for run in runs if run]


def lowdata(out, over_seeds=False):
    """Per method, the mean azimuth at each fraction (None where it did not run): seed 1's, or
    the mean over the seeds that ran, with the most seeds any point had."""
    rows = []
    for label, model, section in METHODS[:4]:
        values, seeds = [], 1
        for fraction in FRACTIONS:
            runs = seed_runs(out, model, fraction, range(2, 10) if over_seeds else ())
            scores = [run[section]["mean_azimuth"] for run in runs if section in run]
            values.append(sum(scores) / len(scores) if scores else None)
            seeds = max(seeds, len(scores))
        rows.append((label, values, seeds))
    return rows


def zero_shot_table(out, tag, what):
    """The shipped model and the baselines, no fine-tuning, on every image of one set
    (run_pose_bench.sh walk, final): per method, then per category."""
    runs = [(label, load(out, model, tag), section) for label, model, section in METHODS
            if model in ("midlevel", "generic", "scratch", "before")]
    runs = [(label, run, section) for label, run, section in runs if run and section in run]
    if not runs:
        return []
    lines = ["", f"| method ({what}, no fine-tuning) | mean azimuth | mean elevation | "
             "all-sample azimuth | all-sample elevation |", "|---|---|---|---|---|"]
    for label, run, section in runs:
        r = run[section]
        lines.append(f"| {label} | {pct(r['mean_azimuth'])} | {pct(r['mean_elevation'])} | "
                     f"{pct(r['azimuth'])} | {pct(r['elevation'])} |")
    categories = sorted(runs[0][1]["stage1"]["per_category"])
    lines += ["", f"| category ({what}) | samples | " +
              " | ".join(label for label, _, _ in runs) + " |", "|---|---|" + "---|" * len(runs)]
    for category in categories:
        per = [run[section]["per_category"].get(category) for _, run, section in runs]
        samples = runs[0][1]["stage1"]["per_category"][category]["samples"]
        lines.append(f"| {category} | {samples} | " +
                     " | ".join(pct(p["azimuth"]) if p else "–" for p in per) + " |")
    return lines


ABLATION = [("normal", "normal"), ("normal + edges", "normal-edges"),
            ("normal + depth", "normal-depth"), ("normal + re-shading", "midlevel"),
            ("normal + edges + depth + re-shading", "all4")]


def ablation_table(out):
    """The paper's choice of mid-level features (run_pose_bench.sh ablation): stage 1 on the
    report split, per seed and over the seeds."""
    rows = []
    for label, stem in ABLATION:
        runs = [load(out, f"ablation-{stem}-seed{seed}", "heldout") for seed in (1, 2, 3)]
        rows.append((label, [run["stage1"] if run else None for run in runs]))
    if not any(any(runs) for _, runs in rows):
        return []
    lines = ["", "| features (stage 1, report split) | mean azimuth: seed 1 / 2 / 3 | mean over "
             "seeds (min–max) | all-sample azimuth, mean over seeds | mean elevation, mean |",
             "|---|---|---|---|---|"]
    for label, runs in rows:
        done = [run for run in runs if run]
        if not done:
            continue
        means = [run["mean_azimuth"] for run in done]
        lines.append(
            f"| {label} | " + " / ".join(pct(run["mean_azimuth"]) if run else "–" for run in runs) +
            f" | {pct(sum(means) / len(means))} ({pct(min(means))}–{pct(max(means))}) | "
            f"{pct(sum(run['azimuth'] for run in done) / len(done))} | "
            f"{pct(sum(run['mean_elevation'] for run in done) / len(done))} |")
    return lines


def candidate_table(out, prefix="candidate", split="train", what="tuning split"):
    """Encoders being chosen (run_pose_bench.sh candidate, catalog-out): stage 1 on a choice
    split, per seed and over the seeds."""
    suffix = f".{split}.json"
    names = sorted({f[len(prefix) + 1:f.rindex("-seed")] for f in os.listdir(
        os.path.join(out, "eval")) if f.startswith(prefix + "-") and f.endswith(suffix)})
    if not names:
        return []
    lines = ["", f"| encoders (stage 1, {what}) | all-sample azimuth: seed 1 / 2 / 3 | mean | "
             "mean azimuth, mean over seeds | all-sample elevation, mean |", "|---|---|---|---|---|"]
    for name in names:
        runs = [load(out, f"{prefix}-{name}-seed{seed}", split) for seed in (1, 2, 3)]
        done = [run["stage1"] for run in runs if run]
        mean = lambda key: pct(sum(run[key] for run in done) / len(done))
        lines.append(f"| {name} | " + " / ".join(pct(run["stage1"]["azimuth"]) if run else "–"
                                                 for run in runs) +
                     f" | {mean('azimuth')} | {mean('mean_azimuth')} | {mean('elevation')} |")
    return lines


GRIDS = [("5 × 3", "midlevel-a5e3"), ("9 × 5", "midlevel"), ("13 × 7", "midlevel-a13e7")]


def grid_table(out):
    """The paper's bin tables: azimuth with 5 / 9 / 13 bins, elevation with 3 / 5 / 7."""
    evaluations = [(label, load(out, model, "heldout")) for label, model in GRIDS]
    if sum(1 for _, e in evaluations if e) < 2:
        return []
    lines = ["", "| method (report) | " + " | ".join(
        f"azimuth, {e['azimuth_bins']} bins (±{e['azimuth_overlap_degrees']:.2f}°)"
        for _, e in evaluations if e) + " | " + " | ".join(
        f"elevation, {e['elevation_bins']} bins" for _, e in evaluations if e) + " |",
        "|---|" + "---|" * (2 * sum(1 for _, e in evaluations if e))]
    for label, section in [("two-stage", "two_stage"), ("stage 1", "stage1"),
                           ("retrieval only", "retrieval")]:
        cells = [pct(e[section]["mean_azimuth"]) if section in e else "–"
                 for _, e in evaluations if e]
        cells += [pct(e[section]["mean_elevation"]) if section in e else "–"
                  for _, e in evaluations if e]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def refine_table(out):
    evaluation = load(out, "midlevel", "heldout.refined")
    if not evaluation:
        return []
    lines = ["", "| method (report) | mean azimuth | mean elevation | median azimuth error | "
             "median rotation error | rotation < 30° |", "|---|---|---|---|---|---|"]
    for label, section in [("two-stage + refinement", "two_stage_refined"),
                           ("two-stage (bin centres)", "two_stage"), ("stage 1", "stage1"),
                           ("retrieval only", "retrieval")]:
        r, c = evaluation[section], evaluation[section]["continuous"]
        lines.append(f"| {label} | {pct(r['mean_azimuth'])} | {pct(r['mean_elevation'])} | "
                     f"{c['median_azimuth_error']:.1f}° | {c['median_rotation_error']:.1f}° | "
                     f"{pct(c['accuracy_30'])} |")
    return lines


def seeds_table(out, key="mean_azimuth", what="mean azimuth"):
    """Stage 1 at every fraction over seeds, the mean and each seed."""
    rows = []
    for label, stem in [("stage 1 (mid-level)", "midlevel"), ("stage 1 (scratch RGB)", "scratch")]:
        cells = []
        for fraction in FRACTIONS:
            values = [run["stage1"][key] for run in seed_runs(out, stem, fraction)]
            cells.append(f"{pct(sum(values) / len(values))} ({', '.join(pct(v) for v in values)})"
                         if len(values) >= 2 else "–")
        rows.append((label, cells))
    if all(cell == "–" for _, cells in rows for cell in cells):
        return []
    lines = ["", f"| over seeds (report: {what}; mean, then each seed) | " +
             " | ".join(f"{100 * f:g} %" for f in FRACTIONS) + " |",
             "|---|" + "---|" * len(FRACTIONS)]
    lines += [f"| {label} | " + " | ".join(cells) + " |" for label, cells in rows]
    return lines


FINAL_LOWDATA = [("stage 1 (mid-level)", "midlevel"),
                 ("stage 1 (generic, trained as normal is)", "generic"),
                 ("stage 1 (scratch RGB)", "scratch"),
                 ("stage 1 (scratch RGB, two blocks)", "scratch-b2")]


def final_lowdata_table(out, key="azimuth", what="all-sample azimuth", mask_side=0, mirror=False):
    """run_pose_bench.sh final-lowdata [MASK_SIDE [mirror]]: stage 1 at every fraction, seeds
    1 2 3, on `final`."""
    tag = (f"mask{mask_side}-" if mask_side else "") + ("mirror-" if mirror else "")
    if mask_side:
        what += f", every stage 1 with the mask at {mask_side}"
    if mirror:
        what += ", trained and scored mirrored"
    cell = {}
    for _, stem in FINAL_LOWDATA:
        for fraction in FRACTIONS:
            runs = [load(out, f"final-lowdata-{tag}{stem}-{fraction:g}-seed{seed}", "final")
                    for seed in (1, 2, 3)]
            cell[stem, fraction] = [run["stage1"][key] if run else None for run in runs]
    if not any(v is not None for values in cell.values() for v in values):
        return []
    lines = ["", f"| stage 1 on `final` ({what}; mean over the seeds that ran, then seed 1 / 2 / 3)"
             " | " + " | ".join(f"{100 * f:g} %" for f in FRACTIONS) + " |",
             "|---|" + "---|" * len(FRACTIONS)]
    for label, stem in FINAL_LOWDATA:
        cells = []
        for fraction in FRACTIONS:
            values = cell[stem, fraction]
            done = [v for v in values if v is not None]
            cells.append(f"{pct(sum(done) / len(done))} (" + " / ".join(
                pct(v) if v is not None else "–" for v in values) + ")" if done else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def mirror_table(out):
    """run_pose_bench.sh mirror: the shipped model with and without test-time mirroring."""
    lines = []
    for split in ("heldout", "final", "final-transfer"):
        for run in ("plain", "mirrored"):
            evaluation = load(out, f"shipped-{run}", split)
            if not evaluation:
                continue
            for label, section in (("two-stage", "two_stage"), ("stage 1", "stage1")):
                r = evaluation[section]
                lines.append(f"| `{split}` | {label}, {run} | {pct(r['azimuth'])} | "
                             f"{pct(r['mean_azimuth'])} | {pct(r['elevation'])} | "
                             f"{pct(r['mean_elevation'])} |")
    if not lines:
        return []
    return ["", "| set | shipped model (test-time mirroring) | all-sample azimuth | mean azimuth | "
            "all-sample elevation | mean elevation |", "|---|---|---|---|---|---|"] + lines


def main():
    out = sys.argv[1]
    if "--series" in sys.argv:
        series = [{"name": SHORT[label] + (f" ({seeds} seeds)" if seeds > 1 else ""),
                   "x": [100 * f for f, v in zip(FRACTIONS, values) if v is not None],
                   "y": [100 * v for v in values if v is not None]}
                  for label, values, seeds in lowdata(out, over_seeds=True)]
        print(json.dumps(series))
        return
    lines = main_tables(out)
    rows = lowdata(out)
    if any(v is not None for _, values, _ in rows for v in values[:3]):
        lines += ["", "| method (report: mean azimuth) | " +
                  " | ".join(f"{100 * f:g} %" for f in FRACTIONS) + " |",
                  "|---|" + "---|" * len(FRACTIONS)]
        for label, values, _ in rows:
            lines.append(f"| {label} | " +
                         " | ".join(pct(v) if v is not None else "–" for v in values) + " |")
    transfer = [(label, load(out, model, "transfer"), section) for label, model, section in METHODS]
    if any(evaluation for _, evaluation, _ in transfer):
        lines += ["", "| method (transfer: no fine-tuning) | mean azimuth | mean elevation | "
                  "all-sample azimuth |", "|---|---|---|---|"]
        for label, evaluation, section in transfer:
            if evaluation and section in evaluation:
                r = evaluation[section]
                lines.append(f"| {label} | {pct(r['mean_azimuth'])} | {pct(r['mean_elevation'])} "
                             f"| {pct(r['azimuth'])} |")
    lines += zero_shot_table(out, "walk", "labelled walk")
    lines += zero_shot_table(out, "final", "final: held-out catalogs, seed 21")
    lines += zero_shot_table(out, "final-transfer", "final-transfer: active-vision, seed 22")
    lines += ablation_table(out) + candidate_table(out) + candidate_table(
        out, "catalog-out", "blendswap", "trained on Scopia, scored on Blend Swap CC-0")
    for mask_side, mirror in ((0, False), (32, False), (32, True)):
        lines += final_lowdata_table(out, mask_side=mask_side, mirror=mirror) + final_lowdata_table(
            out, "mean_azimuth", "mean azimuth", mask_side, mirror)
    lines += grid_table(out) + refine_table(out) + seeds_table(out) + seeds_table(
        out, "azimuth", "all-sample azimuth") + mirror_table(out)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
