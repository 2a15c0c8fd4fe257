#!/usr/bin/env python3
"""Markdown tables of bench/run_test_conditions.sh's results.

Usage: test_conditions_summary.py OUT_DIR
"""
import collections
import glob
import json
import os
import re
import statistics
import sys


def suite_table(out):
    rows = [json.load(open(path)) for path in sorted(glob.glob(f"{out}/suite-*.json"),
                                                     key=os.path.getmtime)]
    if not rows:
        return
    print("| condition | BLAS | other load | ctest | passed / skipped / failed | wall |")
    print("|---|---|---|---|---|---|")
    for row in rows:
        counts = re.match(r"tests: (\d+) passed, (\d+) skipped, (\d+) failed", row["summary"])
        print(f"| {row['condition']} | OpenBLAS {row['blas']} | {row['load']} | "
              f"{'passed' if row['ctest_status'] == 0 else 'FAILED'} | "
              f"{' / '.join(counts.groups()) if counts else row['summary']} | "
              f"{row['seconds']} s |")
    print()


def seeds_table(out):
    for folder in sorted(glob.glob(f"{out}/seeds-*"), key=os.path.getmtime):
        condition = open(f"{folder}/condition").read().strip()
        figures = collections.defaultdict(list)  # (test, figure) -> values
        runs, failed, crashed = collections.Counter(), collections.defaultdict(list), []
        for path in sorted(glob.glob(f"{folder}/*.json")):
            seed = path.rsplit("-", 1)[1].split(".")[0]
            report = json.load(open(path))
            if report.get("crashed"):
                crashed.append(os.path.basename(path))
                continue
            for suite in report["testsuites"]:
                for test in suite["testsuite"]:
                    name = f"{suite['name']}.{test['name']}"
                    runs[name] += 1
                    if test.get("failures"):
                        failed[name].append(seed)
                    for key, value in test.items():
                        try:
                            number = float(value)
                        except (TypeError, ValueError):
                            continue
                        if key not in ("line", "time"):
                            figures[(name, key)].append(number)
        seeds = max(runs.values(), default=0)
        print(f"**{condition}**, {seeds} seeds: "
              f"{sum(runs.values()) - sum(len(s) for s in failed.values())} of "
              f"{sum(runs.values())} test runs passed"
              + (f"; crashed: {', '.join(crashed)}" if crashed else ""))
        for name, bad in sorted(failed.items()):
            print(f"- failed: {name}, seeds {', '.join(bad)}")
        print()
        if figures:
            print("| test | figure | min | median | max |")
            print("|---|---|---|---|---|")
            for (name, key), values in sorted(figures.items()):
                print(f"| {name} | {key} | {min(values):.3f} | {statistics.median(values):.3f} | "
                      f"{max(values):.3f} |")
            print()


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip())
    suite_table(sys.argv[1])
    seeds_table(sys.argv[1])


if __name__ == "__main__":
    main()
