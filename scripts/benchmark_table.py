#!/usr/bin/env python3
"""Turns scripts/benchmark.sh's outputs into Markdown tables."""
import csv
import os
import re
import statistics
import sys


def pct(values, p):
    v = sorted(values)
    if not v:
        return float("nan")
    x = (len(v) - 1) * p / 100.0
    lo = int(x)
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (x - lo)


RUNS = ("fixed", "air", "fixed_1core", "air_1core")
LABELS = {"fixed": "fixed k=10", "air": "air k=10", "fixed_1core": "fixed k=10, 1 core",
          "air_1core": "air k=10, 1 core"}


def rows_ate(out, name, mode):
    """Per-query ATE (m) over the localised queries, from air_hloc_evaluate --per-query."""
    path = os.path.join(out, f"{name}.{mode}.per_query.csv")
    return [float(r["ate_m"]) for r in csv.DictReader(open(path)) if r["ate_m"] != "inf"]


def median_ate(values):
    return statistics.median(values) if values else float("nan")


def main():
    out, datasets = sys.argv[1], sys.argv[2:]
    print("| dataset | mode | localised | median ATE (mm) | median ARE (deg) | "
          "R(0.25m,2°) | R(0.5m,5°) | R(5m,10°) | k*/k | pairs matched |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    timing = []
    for ds in datasets:
        name = os.path.basename(os.path.normpath(ds))
        for mode in RUNS:
            rows = list(csv.DictReader(open(os.path.join(out, f"{name}.{mode}.csv"))))
            ev = open(os.path.join(out, f"{name}.{mode}.eval")).read().splitlines()
            allrow = next(l for l in ev if l.startswith("all")).split()
            n, fail = int(allrow[1]), int(allrow[2])
            ratio = statistics.mean(int(r["k_star"]) / int(r["k"]) for r in rows if int(r["k"]))
            pairs = statistics.mean(int(r["pairs_matched"]) for r in rows)
            print(f"| {name} | {LABELS[mode]} | {n - fail}/{n} | {1000 * median_ate(rows_ate(out, name, mode)):.2f} | "
                  f"{float(allrow[6]):.2f} | {allrow[7]} | {allrow[8]} | {allrow[9]} | "
                  f"{ratio:.3f} | {pairs:.2f} |")
            cols = ["t_features_ms", "t_retrieval_ms", "t_matching_ms", "t_pose_ms"]
            vals = {c: [float(r[c]) for r in rows] for c in cols}
            total = [sum(float(r[c]) for c in cols) for r in rows]
            timing.append((name, mode, vals, total))
    print()
    print("| dataset | mode | features ms (med/p95) | retrieval ms | matching ms | pose ms | "
          "total ms |")
    print("|---|---|---|---|---|---|---|")
    for name, mode, vals, total in timing:
        cells = [f"{pct(v, 50):.1f} / {pct(v, 95):.1f}" for v in vals.values()]
        print(f"| {name} | {LABELS[mode]} | " + " | ".join(cells) +
              f" | {pct(total, 50):.1f} / {pct(total, 95):.1f} |")
    print()
    print("| dataset | build time (s) | map size (MB) | load time (ms) |")
    print("|---|---|---|---|")
    for ds in datasets:
        name = os.path.basename(os.path.normpath(ds))
        build = open(os.path.join(out, f"{name}.build_s")).read().split()[-1] \
            if os.path.exists(os.path.join(out, f"{name}.build_s")) else "?"
        size = os.path.getsize(os.path.join(out, f"{name}.map")) / 1e6
        err = open(os.path.join(out, f"{name}.fixed.stderr")).read()
        m = re.search(r"loaded in (\d+) ms", err)
        print(f"| {name} | {build} | {size:.0f} | {m.group(1) if m else '?'} |")


if __name__ == "__main__":
    main()
