#!/usr/bin/env python3
"""Markdown tables from scripts/trust_benchmark.sh's outputs (OUT_DIR as its argument)."""
import csv
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from benchmark_table import pct  # noqa: E402

SETS = ("gallery", "street")


def log_rows(out, m, q, label):
    return list(csv.DictReader(open(os.path.join(out, f"{m}.{q}.{label}.csv"))))


def errors(out, m, label):
    path = os.path.join(out, f"{m}.{m}.{label}.per_query.csv")
    return {r["name"]: r for r in csv.DictReader(open(path))}


def recall(err):
    ok = sum(1 for r in err.values() if r["ate_m"] != "inf" and float(r["ate_m"]) <= 0.25
             and float(r["are_deg"]) <= 2.0)
    return 100.0 * ok / len(err)


def nees_line(out, m, label):
    text = open(os.path.join(out, f"{m}.{m}.{label}.eval")).read()
    hit = re.search(r"ellipsoid \(chi2 6 dof\): ([0-9.]+|nan) %", text)
    return hit.group(1) if hit else "?"


def passed_confidence(row):
    """Published, or rejected by the in-map score alone (so --no-trust would publish it)."""
    return row["success"] == "1" or "in-map score" in row["message"]


def median(values):
    return pct(values, 50)


def main(out):
    print("| map | queries | published (trust) | published (--no-trust) | R(0.25 m, 2°) trust / no-trust "
          "| NEES inside 95 % trust / no-trust |")
    print("|---|---|---|---|---|---|")
    for m in SETS:
        for q in SETS:
            t = log_rows(out, m, q, "trust")
            pub_t = sum(r["success"] == "1" for r in t)
            # Without the model: the published poses plus those the in-map score rejected.
            pub_n = sum(passed_confidence(r) for r in t)
            if m == q:
                rec = f"{recall(errors(out, m, 'trust')):.1f} / {recall(errors(out, m, 'notrust')):.1f} %"
                nees = f"{nees_line(out, m, 'trust')} / {nees_line(out, m, 'notrust')} %"
            else:
                rec = nees = "(out of map)"
            print(f"| {m} | {q} | {pub_t} / {len(t)} | {pub_n} / {len(t)} | {rec} | {nees} |")

    print()
    print("In-map score (`trust_score`) of the poses that pass the confidence rule: correct "
          "in-map poses (within 0.25 m, 2°; the --no-trust runs, where the score is computed but "
          "not applied) against out-of-map poses (the trust runs' published and score-rejected "
          "poses).")
    print()
    print("| map | poses | n | p1 | p5 | p50 | p95 | p99 | inliers p50 | off-plane p50 | confidence p50 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for m in SETS:
        err = errors(out, m, "notrust")
        inmap = [r for r in log_rows(out, m, m, "notrust") if r["success"] == "1"
                 and err[r["name"]]["ate_m"] != "inf" and float(err[r["name"]]["ate_m"]) <= 0.25
                 and float(err[r["name"]]["are_deg"]) <= 2.0]
        for label, rows in (("in-map, correct", inmap),) + tuple(
                (f"out-of-map ({q} queries)", [r for r in log_rows(out, m, q, "trust")
                                               if passed_confidence(r)]) for q in SETS if q != m):
            s = [float(r["trust_score"]) for r in rows]
            print(f"| {m} | {label} | {len(rows)} | " + " | ".join(
                f"{pct(s, p):.3f}" for p in (1, 5, 50, 95, 99)) +
                f" | {median([float(r['inliers']) for r in rows]):.0f}"
                f" | {median([float(r['off_plane']) for r in rows]):.2f}"
                f" | {median([float(r['confidence']) for r in rows]):.2f} |")

    print()
    print("Simulated VIO prior (`--sim-prior`) against global retrieval, in-map queries, one "
          "matching thread; times are medians under the shared machine's load.")
    print()
    print("| map | retrieval | R(0.25 m, 2°) | pairs matched (mean) | demoted (mean) | matching ms | total ms |")
    print("|---|---|---|---|---|---|---|")
    for m in SETS:
        for label, name in (("global", "notrust"), ("global + trust", "trust"), ("prior + trust", "prior")):
            rows = log_rows(out, m, m, name)
            pairs = sum(float(r["pairs_matched"]) for r in rows) / len(rows)
            demoted = sum(float(r["prior_demoted"]) for r in rows) / len(rows)
            match = median([float(r["t_matching_ms"]) for r in rows])
            total = median([sum(float(r[k]) for k in ("t_features_ms", "t_retrieval_ms",
                                                       "t_matching_ms", "t_pose_ms")) for r in rows])
            print(f"| {m} | {label} | {recall(errors(out, m, name)):.1f} % | {pairs:.2f} | {demoted:.0f} "
                  f"| {match:.1f} | {total:.1f} |")

    print()
    print("The prior as evidence (`trust_prior_support`): in-map queries with a tight simulated "
          "prior at their own pose, out-of-map queries with it along the map's own query path; "
          "without and with re-ranking by it.")
    print()
    print("| map | queries | trust alone | prior support | prior support + re-ranking | "
          "localised through the prior | pairs matched, trust alone / + re-ranking |")
    print("|---|---|---|---|---|---|---|")
    for m in SETS:
        for q in SETS:
            cells = []
            for name in ("trust", "support", "support_rerank"):
                if m == q:
                    cells.append(f"{recall(errors(out, m, name)):.1f} %")
                else:
                    rows = log_rows(out, m, q, name)
                    cells.append(f"{sum(r['success'] == '1' for r in rows)} / {len(rows)} published")
            supported = "/".join(str(sum(r["prior_supported"] == "1" for r in log_rows(out, m, q, n)))
                                 for n in ("support", "support_rerank"))
            pairs = " / ".join(f"{sum(float(r['pairs_matched']) for r in rs) / len(rs):.2f}"
                               for rs in (log_rows(out, m, q, "trust"),
                                          log_rows(out, m, q, "support_rerank")))
            print(f"| {m} | {q} | " + " | ".join(cells) + f" | {supported} | {pairs} |")


if __name__ == "__main__":
    main(sys.argv[1])
