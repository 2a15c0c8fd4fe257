#!/usr/bin/env python3
"""Markdown tables from dmask_real_pix3d_bench's samples (one JSON line each).

  python3 bench/real_pix3d_summary.py samples.jsonl [summary.json]

Splits (../shared/pix3d/README.md): settings are chosen on the S1-test images
whose file number is even ("tuning") and reported on the odd ones ("report");
"all" is both, labelled as such. Each table gives the mean over categories
and the all-sample figure; per-category rows follow for the report split.
"""
import json
import math
import statistics
import sys

PUBLISHED = {  # Pose from Shape (Xiao et al. 2019), Pix3D, from a photograph
    "bed": (59.8, 20.0), "chair": (52.4, 26.6), "desk": (56.6, 26.6)}


def load(path):
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


def split(samples, name):
    if name == "tuning":
        return [s for s in samples if s["even"]]
    if name == "report":
        return [s for s in samples if not s["even"]]
    return samples


def rate(values):
    return 100.0 * sum(values) / len(values) if values else float("nan")


def by_category(samples):
    groups = {}
    for s in samples:
        groups.setdefault(s["category"], []).append(s)
    return dict(sorted(groups.items()))


def mean_and_all(samples, metric):
    """metric(list of samples) -> value; (mean over categories, all samples)."""
    groups = by_category(samples)
    values = [metric(g) for g in groups.values()]
    values = [v for v in values if v == v]
    return (statistics.mean(values) if values else float("nan"), metric(samples))


def retrieval_metric(method, field):
    return lambda g: rate([s[method][field] for s in g if method in s])


def pose_acc(key, field="refined_error"):
    return lambda g: rate([s[key][field] < 30 for s in g if key in s])


def pose_median(key, field="refined_error"):
    def f(g):
        values = [s[key][field] for s in g if key in s]
        return statistics.median(values) if values else float("nan")
    return f


def pose_flip(key):
    return lambda g: rate([s[key]["flip"] for s in g if key in s])


def fmt(pair, digits=1):
    return " / ".join("%.*f" % (digits, v) for v in pair)


def main():
    samples = [s for s in load(sys.argv[1]) if "error" not in s]
    if len(sys.argv) > 2:
        with open(sys.argv[2]) as f:
            run = json.load(f)
        print("%d of %d S1-test annotations have their mask and model in the root (%s); "
              "%.0f s on %d threads; per query (one thread): decode + normalize %.1f ms p50, "
              "index retrieval %.2f ms p50, %.2f ms p99.\n" % (
                  run["samples"], run["annotations"],
                  ", ".join("%d %s" % (n, r) for r, n in run["missing"].items()) or "none missing",
                  run["seconds"], run["threads"], run["decode_ms_p50"], run["retrieve_ms_p50"],
                  run["retrieve_ms_p99"]))
        if run.get("megapixel_queries"):
            print("Decode + normalize + retrieval, p50: %.1f ms for masks of about 1 megapixel "
                  "(0.8-1.25 MP, %d timed), %.1f ms for larger ones (%d).\n" % (
                      run["megapixel_query_ms_p50"], run["megapixel_queries"],
                      run["larger_query_ms_p50"], run["larger_queries"]))
        if run.get("fine_megapixel_query_ms_p50"):
            print("The same about-1-megapixel masks through `dmask retrieve --view-prior "
                  "--fine-cache` (decode, normalize, the border's cut, retrieval with the prior, "
                  "the fine rerank): %.1f ms p50.\n" % run["fine_megapixel_query_ms_p50"])
    geometry = [s["geometry_iou"] for s in samples if "geometry_iou" in s]
    print("Geometry check (annotated model at the annotated camera vs the real mask): "
          "%d samples, IoU mean %.3f, median %.3f, under 0.9: %d.\n" % (
              len(geometry), statistics.mean(geometry), statistics.median(geometry),
              sum(g < 0.9 for g in geometry)))

    methods = [m for m in ("index", "index_prior", "fine_rerank", "descriptor", "exact", "iou",
                           "refined_rerank")
               if any(m in s for s in samples)]
    names = {"index": "index (shortlist + template rerank)",
             "index_prior": "index, ordered with the view prior (`dmask retrieve --view-prior`)",
             "fine_rerank": "index, its best candidates reranked on finer D-masks "
                            "(`dmask retrieve --fine-cache`)",
             "refined_rerank": "index, its best candidates reranked by refined fit "
                               "(`dmask pose --refine`)",
             "descriptor": "the shortlist's descriptor order alone",
             "exact": "exact template matching", "iou": "IoU nearest neighbour (baseline)"}
    print("Retrieval, category given (mean over categories / all samples, %):\n")
    print("| split | method | samples | instance top-1 | top-5 | top-hit azimuth bin | "
          "top-hit elevation bin |")
    print("|---|---|---|---|---|---|---|")
    for name in ("report", "tuning", "all"):
        part = split(samples, name)
        for m in methods:
            with_m = [s for s in part if m in s]
            print("| %s | %s | %d | %s | %s | %s | %s |" % (
                name, names[m], len(with_m),
                fmt(mean_and_all(with_m, retrieval_metric(m, "top1"))),
                fmt(mean_and_all(with_m, retrieval_metric(m, "top5"))),
                fmt(mean_and_all(with_m, retrieval_metric(m, "azimuth"))),
                fmt(mean_and_all(with_m, retrieval_metric(m, "elevation")))))
    print()

    print("Pose from the mask alone (`dmask pose --refine`), rotation error against the "
          "annotation (mean over categories / all samples):\n")
    print("| split | CAD model | Acc@π/6, refined | median error, refined | Acc@π/6, best view | "
          "median error, best view | front/back flips | Acc@π/6, refined, up to the model's "
          "silhouette symmetries |")
    print("|---|---|---|---|---|---|---|---|")
    symmetric = any("symmetric_error" in s.get("pose_given", {}) for s in samples)
    for name in ("report", "tuning", "all"):
        part = split(samples, name)
        for key, label in (("pose_given", "annotated"), ("pose_retrieved", "retrieved")):
            print("| %s | %s | %s | %s° | %s | %s° | %s %% | %s |" % (
                name, label, fmt(mean_and_all(part, pose_acc(key))),
                fmt(mean_and_all(part, pose_median(key))),
                fmt(mean_and_all(part, pose_acc(key, "binned_error"))),
                fmt(mean_and_all(part, pose_median(key, "binned_error"))),
                fmt(mean_and_all(part, pose_flip(key))),
                fmt(mean_and_all(part, pose_acc(key, "symmetric_error"))) if symmetric else "—"))
    print()
    if symmetric:
        print("Silhouette symmetries (turns about the up axis that leave the annotated model's "
              "D-masks the same, mean IoU ≥ 0.95): %d of %d report samples have a model with "
              "one, %d of them the half turn.\n" % (
                  sum(bool(s.get("symmetries")) for s in split(samples, "report")),
                  len(split(samples, "report")),
                  sum(180.0 in s.get("symmetries", []) for s in split(samples, "report"))))
    print("The CAD model the pose from the mask chose (refining the retrieved candidates) is the "
          "annotated instance: %s %% (report), %s %% (tuning), %s %% (all; mean over categories "
          "/ all samples).\n" % tuple(
              fmt(mean_and_all(split(samples, name), lambda g: rate(
                  [s["pose_retrieved"]["instance"] == s["instance"]
                   for s in g if "pose_retrieved" in s and "instance" in s])))
              for name in ("report", "tuning", "all")))

    costs = sorted(s["pose_retrieved"]["ms"] for s in samples
                   if "ms" in s.get("pose_retrieved", {}))
    if costs:
        print("Pose from the mask with the retrieved model (the refined rerank), per query on one "
              "thread, retrieval excluded: %.0f ms p50, %.0f ms p90 (%d queries).\n" % (
                  statistics.median(costs), costs[int(0.9 * (len(costs) - 1))], len(costs)))
    report = split(samples, "report")
    fine_costs = sorted(s["fine_rerank"]["ms"] for s in samples if "fine_rerank" in s)
    if fine_costs:
        print("The fine rerank alone, per query (2 threads busy): %.2f ms p50, %.2f ms p90 "
              "(%d queries).\n" % (statistics.median(fine_costs),
                                   fine_costs[int(0.9 * (len(fine_costs) - 1))], len(fine_costs)))
    for m in [m for m in methods
              if m in ("index", "index_prior", "fine_rerank", "iou", "refined_rerank")]:
        print("Report split, %s: instance top-1 %.1f for the %d masks whose box touches the image "
              "border, %.1f for the %d others.\n" % (
                  names[m], rate([s[m]["top1"] for s in report if s["at_border"] and m in s]),
                  sum(s["at_border"] and m in s for s in report),
                  rate([s[m]["top1"] for s in report if not s["at_border"] and m in s]),
                  sum(not s["at_border"] and m in s for s in report)))

    print("Per category, report split (odd file numbers):\n")
    header = "| category | samples | index top-1 | IoU top-1 | azimuth bin (index) | " \
             "reranked top-1 / azimuth bin | Acc@π/6 / median, annotated | " \
             "Acc@π/6 / median, retrieved | Pose from Shape (photograph) |"
    print(header)
    print("|---|---|---|---|---|---|---|---|---|")
    for category, group in by_category(split(samples, "report")).items():
        published = PUBLISHED.get(category)
        print("| %s | %d | %.1f | %.1f | %.1f | %.1f / %.1f | %.1f / %.1f° | %.1f / %.1f° | %s |" % (
            category, len(group), retrieval_metric("index", "top1")(group),
            retrieval_metric("iou", "top1")(group), retrieval_metric("index", "azimuth")(group),
            retrieval_metric("refined_rerank", "top1")(group),
            retrieval_metric("refined_rerank", "azimuth")(group),
            pose_acc("pose_given")(group), pose_median("pose_given")(group),
            pose_acc("pose_retrieved")(group), pose_median("pose_retrieved")(group),
            "%.1f / %.1f°" % published if published else "—"))

    print()
    if any("pose_given" in s for s in report):
        print("Report split, annotated model: Acc@π/6 %.1f for the %d masks whose box touches the "
              "image border, %.1f for the %d others." % (
                  rate([s["pose_given"]["refined_error"] < 30
                        for s in report if s["at_border"] and "pose_given" in s]),
                  sum(s["at_border"] for s in report),
                  rate([s["pose_given"]["refined_error"] < 30
                        for s in report if not s["at_border"] and "pose_given" in s]),
                  sum(not s["at_border"] for s in report)))
    truth = sorted(s["truth"]["distance"] for s in samples if "distance" in s["truth"])
    if truth and any("pose_given" in s for s in samples):
        pick = lambda v, q: v[min(len(v) - 1, int(q * len(v)))]
        ratios = sorted(abs(math.log(s["pose_given"]["distance"] / s["truth"]["distance"]))
                        for s in samples if "distance" in s["truth"] and "pose_given" in s)
        print("Camera distance (bounding-sphere radii), all samples: 5th / 50th / 95th percentile "
              "%.2f / %.2f / %.2f; the fitted distance (annotated model) is within a factor "
              "%.2f of it at the median." % (pick(truth, 0.05), pick(truth, 0.5),
                                             pick(truth, 0.95), math.exp(pick(ratios, 0.5))))


if __name__ == "__main__":
    main()
