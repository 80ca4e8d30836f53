#!/usr/bin/python3
"""Report of an air_hloc_sweep run: the AIR-HLoc paper's tables and plots.

Usage: scripts/paper_eval.py OUTDIR [--calibration-observations CSV] [--calibration-log TXT]

Reads OUTDIR/{runs,pairs,timing,sweep_meta}.csv written by air_hloc_sweep and writes
OUTDIR/report.md plus PNG plots next to it. Needs only numpy and matplotlib (Debian's
python3-numpy, python3-matplotlib); no scipy.

Conventions (stated in the report too):
- An unlocalised query is a failure: ATE = ARE = inf. Recalls are over all queries.
- Median ATE/ARE are over all queries (inf included, so a median is finite while more
  than half are localised); mean ATE/ARE are over the localised queries only.
- ARE = 2 acos |q_gt^-1 q| in degrees (computed by the sweep).
"""

import argparse
import csv
import math
import os
import sys

import numpy as np

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

RECALLS = [(0.25, 2.0), (0.5, 5.0), (5.0, 10.0)]
METHODS = ["hloc", "air", "air_ee", "air_plus"]
LABELS = {"hloc": "HLoc (fixed k)", "air": "AIR-HLoc (paper)", "air_ee": "AIR-HLoc + early exit",
          "air_plus": "AIR-HLoc + early exit + escalation + guided (default)"}
COLOURS = {"hloc": "tab:blue", "air": "tab:orange", "air_ee": "tab:green", "air_plus": "tab:red"}
CLASSES = ["easy", "medium", "hard"]


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def fnum(x):
    return float(x)


def fmt(x, digits=3):
    if x is None:
        return "-"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf"
    return f"{x:.{digits}f}"


def md_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(out) + "\n"


def median_all(values):
    """Median with failures (inf) included; inf when half or more failed."""
    v = np.asarray(values, dtype=float)
    return float(np.median(v)) if v.size else float("nan")


def mean_localised(values):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.mean(v)) if v.size else float("nan")


def rankdata(x):
    """Average ranks (1-based), ties sharing their mean rank, as scipy.stats.rankdata."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="mergesort")
    ranks = np.empty(len(x), dtype=float)
    sx = x[order]
    i = 0
    while i < len(x):
        j = i
        while j + 1 < len(x) and sx[j + 1] == sx[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1.0
        i = j + 1
    return ranks


def pearson(x, y):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(x) < 3 or np.std(x) == 0 or np.std(y) == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


def spearman(x, y):
    return pearson(rankdata(x), rankdata(y))


def strength(r):
    a = abs(r)
    if math.isnan(a):
        return "undefined"
    if a < 0.1:
        return "negligible"
    if a < 0.3:
        return "weak"
    if a < 0.5:
        return "moderate"
    if a < 0.7:
        return "moderately strong"
    return "strong"


class Runs:
    """runs.csv grouped by (method, k)."""

    def __init__(self, rows):
        self.rows = rows
        self.groups = {}
        for r in rows:
            self.groups.setdefault((r["method"], int(r["k"])), []).append(r)
        self.queries = sorted({r["query"] for r in rows})

    def ks(self, method):
        return sorted(k for (m, k) in self.groups if m == method)

    def get(self, method, k, cls=None, condition=None):
        rows = self.groups.get((method, k), [])
        if cls is not None:
            rows = [r for r in rows if r["difficulty"] == cls]
        if condition is not None:
            rows = [r for r in rows if r["condition"] == condition]
        return rows


def summarise(rows):
    ate = [fnum(r["ate_m"]) for r in rows]
    are = [fnum(r["are_deg"]) for r in rows]
    n = len(rows)
    s = {
        "n": n,
        "localised": sum(int(r["success"]) for r in rows),
        "median_ate": median_all(ate),
        "median_are": median_all(are),
        "mean_ate": mean_localised(ate),
        "mean_are": mean_localised(are),
        "recalls": [],
        "k_star": float(np.mean([int(r["k_star"]) for r in rows])) if n else float("nan"),
        "pairs": float(np.mean([int(r["pairs_matched"]) for r in rows])) if n else float("nan"),
        "ratio": float(np.mean([int(r["k_star"]) / int(r["k"]) for r in rows])) if n else float("nan"),
        "pairs_ratio": float(np.mean([int(r["pairs_matched"]) / int(r["k"]) for r in rows]))
        if n else float("nan"),
        "emulated_ms": float(np.median([fnum(r.get("emulated_matching_ms", "nan")) for r in rows]))
        if n else float("nan"),
    }
    for m, d in RECALLS:
        hits = sum(1 for a, b in zip(ate, are) if a <= m and b <= d)
        s["recalls"].append(hits / n if n else float("nan"))
    return s


def savefig(fig, outdir, name):
    path = os.path.join(outdir, name)
    fig.tight_layout()
    tmp = os.path.join(outdir, ".tmp-" + name)
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, path)
    plt.close(fig)
    return name


def plot_metric_vs_k(runs, outdir, name, title, cls=None):
    """Mean and median ATE and ARE vs k for the three methods."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, unit in [(axes[0], "ate", "ATE (m)"), (axes[1], "are", "ARE (deg)")]:
        for m in METHODS:
            ks = runs.ks(m)
            if not ks:
                continue
            sums = [summarise(runs.get(m, k, cls=cls)) for k in ks]
            med = [s["median_" + key] for s in sums]
            mean = [s["mean_" + key] for s in sums]
            ax.plot(ks, med, "-o", color=COLOURS[m], label=LABELS[m] + ", median")
            ax.plot(ks, mean, "--s", color=COLOURS[m], alpha=0.7, markersize=4,
                    label=LABELS[m] + ", mean (localised)")
        ax.set_xlabel("k (images retrieved)")
        ax.set_ylabel(unit + ", log scale")
        ax.set_yscale("log")
        ax.set_title(f"{title}: {unit.split()[0]} vs k")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    return savefig(fig, outdir, name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir")
    ap.add_argument("--calibration-observations", help="CSV from air_hloc_calibrate")
    ap.add_argument("--calibration-log", help="stdout of air_hloc_calibrate")
    ap.add_argument("--title", default=None)
    args = ap.parse_args()
    outdir = args.outdir
    for f in ["runs.csv", "pairs.csv", "sweep_meta.csv"]:
        if not os.path.exists(os.path.join(outdir, f)):
            sys.exit(f"paper_eval.py: error: {os.path.join(outdir, f)} is missing "
                     "(run air_hloc_sweep --out OUTDIR first)")
    meta = {r["key"]: r["value"] for r in read_csv(os.path.join(outdir, "sweep_meta.csv"))}
    runs = Runs(read_csv(os.path.join(outdir, "runs.csv")))
    pairs = read_csv(os.path.join(outdir, "pairs.csv"))
    timing_path = os.path.join(outdir, "timing.csv")
    timing = read_csv(timing_path) if os.path.exists(timing_path) else []
    title = args.title or os.path.basename(os.path.normpath(meta.get("dataset", outdir)))

    md = [f"# AIR-HLoc evaluation: {title}\n"]
    md.append(
        f"Map `{meta.get('map')}` ({meta.get('map_images')} images), "
        f"{meta.get('queries')} test queries of `{meta.get('dataset')}`. "
        f"AIR thresholds gamma_low = {meta.get('gamma_low')}, gamma_high = "
        f"{meta.get('gamma_high')} ({meta.get('thresholds')}), alpha = {meta.get('alpha')}, "
        f"beta = {meta.get('beta')}, n = {meta.get('n')}. Early exit: at least "
        f"{meta.get('early_exit_min_inliers')} inliers, then the next image must agree (at least "
        f"{meta.get('early_exit_min_next_agreeing', '?')} correspondences and a fraction "
        f"{meta.get('early_exit_min_next_inlier_ratio')} within the RANSAC threshold). "
        f"Matching threads: {meta.get('threads')}.\n")
    md.append(
        "Conventions: an unlocalised query is a failure (ATE = ARE = inf). Recalls are over all "
        "queries. Medians are over all queries (failures included, so a median is inf when half "
        "or more failed); means are over the localised queries only. "
        "ARE = 2 acos|q_gt^-1 q|.\n")

    # Accuracy tables ---------------------------------------------------------------
    rec_names = [f"R({m} m, {d} deg)" for m, d in RECALLS]
    classes = {c: sum(1 for r in runs.get("hloc", runs.ks("hloc")[0]) if r["difficulty"] == c)
               for c in CLASSES}
    md.append("Query classes under these thresholds (S is the same for every k): " +
              ", ".join(f"{c} {classes[c]}" for c in CLASSES) + ".\n")
    total_q = sum(classes.values())
    dominant = max(CLASSES, key=lambda c: classes[c])
    if total_q and classes[dominant] >= 0.95 * total_q:
        frac = {"easy": "ceil(alpha k)", "medium": "ceil(beta k)", "hard": "k"}[dominant]
        md.append(f"Note: {classes[dominant]} of {total_q} queries are {dominant}, so AIR acts "
                  f"here almost like a fixed k* = {frac}; the split by S tertiles below shows "
                  "how accuracy depends on S regardless of the thresholds.\n")

    # Headline comparison at k = 10 (or the nearest k present in all methods).
    common = sorted(set.intersection(*(set(runs.ks(m)) for m in METHODS)))
    k_head = 10 if 10 in common else (common[len(common) // 2] if common else None)
    t_by = {}
    for r in timing:
        t_by.setdefault((r["method"], int(r["k"])), []).append(r)
    if k_head is not None:
        md.append(f"## Headline: fixed k = {k_head} vs AIR k = {k_head} and its extensions\n")
        rows = []
        base_tm = None
        for m in METHODS:
            s = summarise(runs.get(m, k_head))
            t = t_by.get((m, k_head), [])
            tm = float(np.median([fnum(x["matching_ms"]) for x in t])) if t else float("nan")
            tt = float(np.median([fnum(x["total_ms"]) for x in t])) if t else float("nan")
            if m == "hloc":
                base_tm = tm
            rel = (f"{100 * (tm / base_tm - 1):+.0f}%"
                   if base_tm and not math.isnan(tm) and m != "hloc" else "-")
            rows.append([LABELS[m]] + [fmt(100 * x, 1) for x in s["recalls"]] +
                        [fmt(1000 * s["median_ate"], 2), fmt(s["median_are"], 3), fmt(s["pairs_ratio"]),
                         fmt(s["pairs"], 2), fmt(tm, 1), rel, fmt(tt, 1)])
        md.append(md_table(["method"] + [n + " %" for n in rec_names] +
                           ["median ATE (mm)", "median ARE (deg)", "retrieved ratio",
                            "pairs matched", "matching ms (median)", "vs HLoc",
                            "total ms (median)"], rows))
        md.append("Retrieved ratio = images matched / k (AIR: k*/k; with early exit the images "
                  "actually matched, at most k*, or k after an escalation). Guided matching "
                  "projects the top-k images' 3D points instead of matching the images; its "
                  "time is in the matching time. "
                  "Times are medians of the real `Localiser::Localise` per setting "
                  f"(timing.csv, {meta.get('timing_queries')} queries).\n")
        conds = sorted({r["condition"] for r in runs.rows})
        if len(conds) > 1:
            md.append(f"Recall R(0.25 m, 2 deg) at k = {k_head} by query condition:\n")
            rows = []
            for c in conds:
                row = [c, str(len(runs.get("hloc", k_head, condition=c)))]
                for m in METHODS:
                    s = summarise(runs.get(m, k_head, condition=c))
                    row.append(fmt(100 * s["recalls"][0], 1))
                rows.append(row)
            md.append(md_table(["condition", "queries"] + [LABELS[m] + " %" for m in METHODS],
                               rows))

    md.append("## Accuracy vs k\n")
    rows = []
    for m in METHODS:
        for k in runs.ks(m):
            s = summarise(runs.get(m, k))
            rows.append([LABELS[m], k, f"{s['localised']}/{s['n']}", fmt(s["mean_ate"]),
                         fmt(s["median_ate"]), fmt(s["mean_are"], 2), fmt(s["median_are"], 2)] +
                        [fmt(100 * x, 1) for x in s["recalls"]])
    md.append(md_table(["method", "k", "localised", "mean ATE (m)", "median ATE (m)",
                        "mean ARE (deg)", "median ARE (deg)"] + [n + " %" for n in rec_names],
                       rows))
    md.append(f"![ATE and ARE vs k]({plot_metric_vs_k(runs, outdir, 'ate_are_vs_k.png', 'All queries')})\n")

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for i, (ax, (mt, dg)) in enumerate(zip(axes, RECALLS)):
        for m in METHODS:
            ks = runs.ks(m)
            ax.plot(ks, [100 * summarise(runs.get(m, k))["recalls"][i] for k in ks], "-o",
                    color=COLOURS[m], label=LABELS[m])
        ax.set_xlabel("k (images retrieved)")
        ax.set_ylabel("recall (%)")
        ax.set_title(f"Recall at ({mt} m, {dg} deg)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    md.append(f"![Recalls vs k]({savefig(fig, outdir, 'recall_vs_k.png')})\n")

    # Retrieved ratio and matching time ---------------------------------------------
    md.append("## Retrieved ratio and matching time vs k\n")
    rows = []
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in ["air", "air_ee", "air_plus"]:
        ks = runs.ks(m)
        sums = [summarise(runs.get(m, k)) for k in ks]
        key = "ratio" if m == "air" else "pairs_ratio"
        ax.plot(ks, [s[key] for s in sums], "-o", color=COLOURS[m],
                label=LABELS[m] + (" (k*/k)" if m == "air" else " (pairs matched / k)"))
        for k, s in zip(ks, sums):
            rows.append([LABELS[m], k, fmt(s["k_star"], 2), fmt(s["pairs"], 2), fmt(s["ratio"]),
                         fmt(s["pairs_ratio"])])
    ax.axhline(1.0, color=COLOURS["hloc"], linestyle=":", label=LABELS["hloc"] + " (1)")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("k (images retrieved)")
    ax.set_ylabel("retrieved ratio")
    ax.set_title("Images matched relative to k")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    md.append(md_table(["method", "k", "mean k*", "mean pairs matched", "k*/k",
                        "pairs matched / k"], rows))
    md.append(f"![Retrieved ratio vs k]({savefig(fig, outdir, 'retrieved_ratio_vs_k.png')})\n")

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    rows = []
    for m in METHODS:
        ks = [k for k in runs.ks(m) if t_by.get((m, k))]
        if ks:
            med = [float(np.median([fnum(x["matching_ms"]) for x in t_by[(m, k)]])) for k in ks]
            mean = [float(np.mean([fnum(x["matching_ms"]) for x in t_by[(m, k)]])) for k in ks]
            ax.plot(ks, med, "-o", color=COLOURS[m], label=LABELS[m] + ", median (measured)")
            for k, a, b in zip(ks, med, mean):
                t = t_by[(m, k)]
                rows.append([LABELS[m], k, len(t), fmt(a, 1), fmt(b, 1),
                             fmt(float(np.median([fnum(x["features_ms"]) for x in t])), 1),
                             fmt(float(np.median([fnum(x["retrieval_ms"]) for x in t])), 1),
                             fmt(float(np.median([fnum(x["pose_ms"]) for x in t])), 1),
                             fmt(float(np.median([fnum(x["total_ms"]) for x in t])), 1)])
        else:
            ks = runs.ks(m)
            ax.plot(ks, [summarise(runs.get(m, k))["emulated_ms"] for k in ks], "--",
                    color=COLOURS[m], label=LABELS[m] + ", median (sum of per-pair times)")
    ax.set_xlabel("k (images retrieved)")
    ax.set_ylabel("matching time, runtime 3 (ms)")
    ax.set_title("2D-2D matching time per query vs k")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    md.append(f"![Matching time vs k]({savefig(fig, outdir, 'matching_time_vs_k.png')})\n")
    if rows:
        md.append("Stage times of the real `Localiser::Localise` (ms; runtime 1-4 = features, "
                  "retrieval, matching, pose):\n")
        md.append(md_table(["method", "k", "queries", "matching median", "matching mean",
                            "features median", "retrieval median", "pose median",
                            "total median"], rows))
    if "timing_compared" in meta:
        md.append(f"Consistency: {meta['timing_mismatches']} of {meta['timing_compared']} timed "
                  "runs of the real localiser disagree with the sweep's cached-match evaluation "
                  "(k*, pairs matched, success, pose).\n")

    # Difficulty split ----------------------------------------------------------------
    md.append("## Accuracy vs k by query difficulty\n")
    md.append("Classes are AIR's (S against gamma_low / gamma_high). The same split by tertiles of "
              "S follows, which stays informative when the thresholds put (nearly) all queries "
              "in one class.\n")
    rows = []
    for c in CLASSES:
        for m in ["hloc", "air"]:
            for k in runs.ks(m):
                sel = runs.get(m, k, cls=c)
                if not sel:
                    continue
                s = summarise(sel)
                rows.append([c, LABELS[m], k, s["n"], fmt(s["median_ate"]), fmt(s["mean_ate"]),
                             fmt(s["median_are"], 2), fmt(s["mean_are"], 2),
                             fmt(100 * s["recalls"][0], 1)])
    md.append(md_table(["class", "method", "k", "queries", "median ATE", "mean ATE",
                        "median ARE", "mean ARE", "R(0.25 m, 2 deg) %"], rows))
    scores = {}
    for r in runs.get("hloc", runs.ks("hloc")[0]):
        scores[r["query"]] = fnum(r["score"])
    qs = sorted(scores, key=lambda q: scores[q])
    n3 = len(qs)
    tertile = {}
    for i, q in enumerate(qs):
        tertile[q] = ["low S", "mid S", "high S"][min(2, 3 * i // max(1, n3))]

    def group_figure(groups, name, what):
        """groups: list of (title, predicate on a runs row)."""
        fig, axes = plt.subplots(2, 3, figsize=(15, 8))
        for col, (gname, pred) in enumerate(groups):
            for row, (key, unit) in enumerate([("ate", "ATE (m)"), ("are", "ARE (deg)")]):
                ax = axes[row][col]
                count = 0
                for m in ["hloc", "air"]:
                    ks = runs.ks(m)
                    sums = [summarise([r for r in runs.get(m, k) if pred(r)]) for k in ks]
                    if not sums or sums[0]["n"] == 0:
                        continue
                    count = sums[0]["n"]
                    ax.plot(ks, [s["median_" + key] for s in sums], "-o", color=COLOURS[m],
                            label=LABELS[m] + ", median")
                    ax.plot(ks, [s["mean_" + key] for s in sums], "--s", color=COLOURS[m],
                            alpha=0.7, markersize=4, label=LABELS[m] + ", mean (localised)")
                ax.set_title(f"{gname} ({count} queries): {unit.split()[0]} vs k")
                ax.set_xlabel("k (images retrieved)")
                ax.set_ylabel(unit + ", log scale")
                ax.grid(True, which="both", alpha=0.3)
                if ax.lines:
                    ax.set_yscale("log")
                    ax.legend(fontsize=7)
                else:
                    ax.text(0.5, 0.5, f"no {what} in this group", ha="center", va="center",
                            transform=ax.transAxes)
        return savefig(fig, outdir, name)

    fig_classes = group_figure(
        [(f"{c} (AIR class)", (lambda c_: lambda r: r["difficulty"] == c_)(c)) for c in CLASSES],
        "difficulty_vs_k.png", "queries")
    md.append(f"![ATE/ARE vs k by AIR class]({fig_classes})\n")
    fig_tertiles = group_figure(
        [(t, (lambda t_: lambda r: tertile[r["query"]] == t_)(t))
         for t in ["high S", "mid S", "low S"]],
        "score_tertiles_vs_k.png", "queries")

    rows = []
    for t in ["high S", "mid S", "low S"]:
        sel_q = {q for q in qs if tertile[q] == t}
        if not sel_q:
            continue
        lo = min(scores[q] for q in sel_q)
        hi = max(scores[q] for q in sel_q)
        for m in ["hloc", "air"]:
            for k in runs.ks(m):
                s = summarise([r for r in runs.get(m, k) if r["query"] in sel_q])
                rows.append([f"{t} [{lo:.3f}, {hi:.3f}]", LABELS[m], k, s["n"],
                             fmt(s["median_ate"]), fmt(s["mean_ate"]), fmt(s["median_are"], 2),
                             fmt(100 * s["recalls"][0], 1), fmt(s["ratio"])])
    md.append(md_table(["S tertile", "method", "k", "queries", "median ATE", "mean ATE",
                        "median ARE", "R(0.25 m, 2 deg) %", "k*/k"], rows))
    md.append(f"![ATE/ARE vs k by S tertile]({fig_tertiles})\n")

    # MLIP ----------------------------------------------------------------------------
    md.append("## MLIP: accuracy gained per extra image (HLoc)\n")
    hk = runs.ks("hloc")
    if 1 in hk and len(hk) > 1:
        # Means over the queries localised at every k, so that a change in the mean is not
        # a change in which queries are averaged; medians over all queries.
        ok = None
        for k in hk:
            loc = {r["query"] for r in runs.get("hloc", k) if int(r["success"])}
            ok = loc if ok is None else ok & loc

        def stat(k, key, kind):
            rows_k = runs.get("hloc", k)
            if kind == "mean":
                v = [fnum(r[key]) for r in rows_k if r["query"] in ok]
                return float(np.mean(v)) if v else float("nan")
            return median_all([fnum(r[key]) for r in rows_k])

        rows = []
        zt_mean, zr_mean, zt_med, zr_med = [], [], [], []
        base = {(key, kind): stat(1, key, kind) for key in ["ate_m", "are_deg"]
                for kind in ["mean", "median"]}
        for k in hk[1:]:
            z = {}
            for key in ["ate_m", "are_deg"]:
                for kind in ["mean", "median"]:
                    z[(key, kind)] = -(stat(k, key, kind) - base[(key, kind)]) / (k - 1)
            zt_mean.append(z[("ate_m", "mean")])
            zr_mean.append(z[("are_deg", "mean")])
            zt_med.append(z[("ate_m", "median")])
            zr_med.append(z[("are_deg", "median")])
            rows.append([k, fmt(1000 * z[("ate_m", "mean")], 3), fmt(z[("are_deg", "mean")], 4),
                         fmt(1000 * z[("ate_m", "median")], 3), fmt(z[("are_deg", "median")], 4)])
        md.append("zeta_T(k) = -(ATE(k) - ATE(1)) / (k - 1), zeta_R(k) likewise with ARE. The "
                  "*mean* columns use the mean over the "
                  f"{len(ok)} queries localised at every k (the primary numbers); the *median* "
                  "columns the median over all queries. Positive: each image beyond the first "
                  "improved the error by that much on average.\n")
        md.append(md_table(["k", "zeta_T mean (mm/image)", "zeta_R mean (deg/image)",
                            "zeta_T median (mm/image)", "zeta_R median (deg/image)"], rows))
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        axes[0].plot(hk[1:], [1000 * z for z in zt_mean], "-o", label="mean (common localised set)")
        axes[0].plot(hk[1:], [1000 * z for z in zt_med], "--s", label="median (all queries)")
        axes[0].set_ylabel("zeta_T (mm per image)")
        axes[0].set_title("MLIP, translation")
        axes[1].plot(hk[1:], zr_mean, "-o", label="mean (common localised set)")
        axes[1].plot(hk[1:], zr_med, "--s", label="median (all queries)")
        axes[1].set_ylabel("zeta_R (deg per image)")
        axes[1].set_title("MLIP, rotation")
        for ax in axes:
            ax.axhline(0, color="grey", linewidth=0.8)
            ax.set_xlabel("k (images retrieved)")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        md.append(f"![MLIP]({savefig(fig, outdir, 'mlip.png')})\n")
    else:
        md.append("Needs HLoc k = 1 and at least one larger k in the sweep.\n")

    # Correlation ---------------------------------------------------------------------
    md.append("## Global similarity vs match ratio\n")
    sim = np.array([fnum(p["similarity"]) for p in pairs])
    ratio = np.array([fnum(p["match_ratio"]) for p in pairs])
    if len(sim) >= 3:
        pcc, scc = pearson(sim, ratio), spearman(sim, ratio)
        # Within-query correlation: does a higher-ranked image of the same query match
        # better? Separates ranking quality from query-level effects (night, blur).
        by_q = {}
        for p, s_, r_ in zip(pairs, sim, ratio):
            by_q.setdefault(p["query"], ([], []))
            by_q[p["query"]][0].append(s_)
            by_q[p["query"]][1].append(r_)
        within = [pearson(a, b) for a, b in by_q.values() if len(a) >= 3]
        within = [w for w in within if not math.isnan(w)]
        wmean = float(np.mean(within)) if within else float("nan")
        md.append(md_table(["pairs", "Pearson (PCC)", "Spearman", "mean within-query Pearson"],
                           [[len(sim), fmt(pcc), fmt(scc), fmt(wmean)]]))
        md.append(
            f"Over all {len(sim)} query/retrieved-image pairs the global-descriptor similarity and "
            f"the match ratio M/N (2D-2D matches over query keypoints) have a Pearson coefficient "
            f"of {pcc:.2f} ({strength(pcc)}) and a Spearman coefficient of {scc:.2f} "
            f"({strength(scc)}); the paper reports PCC 0.51-0.72 for NetVLAD on its datasets, so "
            f"this correlation is " +
            ("within" if 0.51 <= round(pcc, 2) <= 0.72
             else ("above" if pcc > 0.72 else "below")) +
            " that range. Within a single query's ranking the mean Pearson coefficient is "
            f"{wmean:.2f} ({strength(wmean)}).\n")
        fig, ax = plt.subplots(figsize=(6.5, 5))
        ax.scatter(sim, ratio, s=4, alpha=0.25)
        if np.std(sim) > 0:
            a, b = np.polyfit(sim, ratio, 1)
            xs = np.linspace(sim.min(), sim.max(), 50)
            ax.plot(xs, a * xs + b, color="red", label=f"least squares, PCC {pcc:.2f}, "
                    f"Spearman {scc:.2f}")
            ax.legend(fontsize=8)
        ax.set_xlabel("global similarity (cosine, VLAD)")
        ax.set_ylabel("match ratio M/N")
        ax.set_title("Similarity vs match ratio, all query/retrieved pairs")
        ax.grid(True, alpha=0.3)
        md.append(f"![Similarity vs match ratio]({savefig(fig, outdir, 'similarity_vs_match_ratio.png')})\n")

    # Calibration ---------------------------------------------------------------------
    if args.calibration_observations and os.path.exists(args.calibration_observations):
        md.append("## Threshold calibration (pseudo-queries)\n")
        if args.calibration_log and os.path.exists(args.calibration_log):
            with open(args.calibration_log) as f:
                md.append("```\n" + f.read().strip() + "\n```\n")
        obs = read_csv(args.calibration_observations)
        by = {}
        for o in obs:
            by.setdefault(o["name"], {})[int(o["k"])] = o
        names = sorted(by, key=lambda n_: fnum(next(iter(by[n_].values()))["score"]))
        kmax = max(int(o["k"]) for o in obs)
        bins = np.array_split(np.arange(len(names)), min(4, len(names)))
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        rows = []
        for b in bins:
            sel = [names[i] for i in b]
            lo = fnum(next(iter(by[sel[0]].values()))["score"])
            hi = fnum(next(iter(by[sel[-1]].values()))["score"])
            rel = []
            for kp in range(1, kmax + 1):
                good = 0
                for nm in sel:
                    o = by[nm].get(kp) or by[nm][max(by[nm])]
                    good += int(o["localised"]) and fnum(o["position_m"]) <= 0.25 and \
                        fnum(o["rotation_deg"]) <= 2.0
                rel.append(good / len(sel))
            ax.plot(range(1, kmax + 1), [100 * r for r in rel], "-o", markersize=3,
                    label=f"S in [{lo:.3f}, {hi:.3f}] ({len(sel)})")
            rows.append([f"[{lo:.3f}, {hi:.3f}]", len(sel)] + [fmt(100 * r, 0) for r in rel])
        ax.set_xlabel("k' (images matched)")
        ax.set_ylabel("reliable pseudo-queries (%), 0.25 m / 2 deg")
        ax.set_title("Pseudo-query reliability vs images matched, by score")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        md.append(md_table(["S range", "pseudo-queries"] + [f"k'={k}" for k in range(1, kmax + 1)],
                           rows))
        md.append(f"![Calibration]({savefig(fig, outdir, 'calibration_reliability.png')})\n")

    grid_path = os.path.join(outdir, "grid.csv")
    if os.path.exists(grid_path):
        md.extend(grid_section(read_csv(grid_path), meta))

    write_atomically(os.path.join(outdir, "report.md"), "\n".join(md))
    print(f"wrote {os.path.join(outdir, 'report.md')}")


def write_atomically(path, text):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def grid_section(grid, meta):
    """Calibrated thresholds against the best hand-picked pair of a small grid."""
    groups = {}
    for r in grid:
        groups.setdefault((r["method"], float(r["gamma_low"]), float(r["gamma_high"])), []).append(r)
    cal = (float(meta.get("gamma_low", "nan")), float(meta.get("gamma_high", "nan")))
    label = meta.get("thresholds", "in effect")
    k = grid[0]["k"] if grid else "?"
    out = [f"## {label.capitalize()} thresholds against a hand-picked grid (k = {k})\n",
           "Every pair gamma_low <= gamma_high from the grid, evaluated on the test queries "
           "(which a hand-tuner would look at, and calibration does not). Best = highest "
           "R(0.25 m, 2 deg), then fewest pairs matched; cheapest = fewest pairs matched among "
           f"the grid pairs that reach the {label} pair's recall.\n"]
    rows = []
    for method in ["air", "air_plus"]:
        sums = {(gl, gh): summarise(rs) for (m, gl, gh), rs in groups.items() if m == method}
        if not sums:
            continue
        c = sums.get(cal)
        grid_only = {p: s for p, s in sums.items() if p != cal}
        if not grid_only or c is None:
            continue
        best = max(grid_only, key=lambda p: (round(grid_only[p]["recalls"][0], 6),
                                             -grid_only[p]["pairs"]))
        reach = [p for p, s in grid_only.items() if s["recalls"][0] >= c["recalls"][0] - 1e-9]
        cheapest = min(reach, key=lambda p: grid_only[p]["pairs"]) if reach else None
        for name, p in [(label, cal), ("best grid pair", best), ("cheapest grid pair", cheapest)]:
            if p is None:
                rows.append([LABELS[method], name, "-", "-", "-", "-", "-"])
                continue
            s = sums[p]
            rows.append([LABELS[method], name, f"{p[0]:.3f} / {p[1]:.3f}",
                         fmt(100 * s["recalls"][0], 1), fmt(1000 * s["median_ate"], 2), fmt(s["k_star"], 2),
                         fmt(s["pairs"], 2)])
    out.append(md_table(["rule", "thresholds", "gamma_low / gamma_high", "R(0.25 m, 2 deg) %",
                         "median ATE (mm)", "mean k*", "pairs matched"], rows))
    return out


if __name__ == "__main__":
    main()
