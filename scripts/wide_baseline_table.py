#!/usr/bin/env python3
"""Markdown table of scripts/ablation_runs.sh's runs: recall by distance to the nearest
mapping camera, wrong poses published, pairs matched and time per query.

Usage: wide_baseline_table.py DATASET OUT_DIR KEY=LABEL ...
Reads DATASET/queries.txt (frame condition distance) and, per KEY, OUT_DIR/KEY.per_query.csv
(air_hloc_evaluate --per-query) and OUT_DIR/KEY.csv (air_hloc_localise --log)."""
import csv
import os
import statistics
import sys

BINS = ((0.0, 0.5), (0.5, 2.0), (2.0, 5.0))


def stem(name):
    return name[:-len(".color.jpg")] if name.endswith(".color.jpg") else name


def distances(dataset):
    out = {}
    with open(os.path.join(dataset, "queries.txt")) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            out[stem(parts[0])] = float(parts[2]) if len(parts) > 2 else -1.0
    return out


def row(dataset_dist, out, key, label):
    errors = {stem(r["name"]): r for r in csv.DictReader(open(os.path.join(out, key + ".per_query.csv")))}
    log = list(csv.DictReader(open(os.path.join(out, key + ".csv"))))

    def good(r):
        return r["localised"] == "1" and float(r["ate_m"]) <= 0.25 and float(r["are_deg"]) <= 2.0

    def wrong(r):
        return r["localised"] == "1" and (float(r["ate_m"]) > 0.5 or float(r["are_deg"]) > 5.0)

    cells = []
    for lo, hi in BINS:
        names = [n for n, d in dataset_dist.items() if lo <= d < hi]
        hits = sum(good(errors[n]) for n in names if n in errors)
        cells.append(f"{100.0 * hits / len(names):.1f} % ({len(names)})" if names else "—")
    total = sum(good(r) for r in errors.values())
    wrong_count = sum(wrong(r) for r in errors.values())
    pairs = statistics.mean(int(r["pairs_matched"]) for r in log)
    matching = statistics.mean(float(r["t_matching_ms"]) for r in log)
    total_ms = statistics.mean(
        sum(float(r[c]) for c in ("t_features_ms", "t_retrieval_ms", "t_matching_ms", "t_pose_ms"))
        for r in log)
    return (f"| {label} | {' | '.join(cells)} | **{100.0 * total / len(errors):.1f} %** | "
            f"{wrong_count} | {pairs:.2f} | {matching:.1f} | {total_ms:.1f} |")


def main():
    dataset, out, runs = sys.argv[1], sys.argv[2], sys.argv[3:]
    dist = distances(dataset)
    head = " | ".join(f"R {lo:g}–{hi:g} m" for lo, hi in BINS)
    print(f"| setting | {head} | R(0.25 m, 2°) all | wrong poses published | pairs matched | "
          "matching ms (mean) | total ms (mean) |")
    print("|---" * (len(BINS) + 6) + "|")
    for run in runs:
        key, label = run.split("=", 1)
        print(row(dist, out, key, label))


if __name__ == "__main__":
    main()
