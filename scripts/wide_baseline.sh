#!/usr/bin/env bash
# The wide-baseline benchmark and the ablations of escalation beyond k (docs/benchmarks.md
# §14): each setting localises every query of DATASET with one matching thread, one run at a
# time, then air_hloc_evaluate; the table gives recall(0.25 m, 2°) by distance to the nearest
# mapping camera (queries.txt), wrong poses published (> 0.5 m or 5°), pairs matched and
# mean time per query.
# Usage: scripts/wide_baseline.sh DATASET [MAP]
#   MAP: a built (and calibrated) map; default $OUT/NAME.map, built and calibrated if missing.
#   AIR_HLOC_WIDE_ROWS: "key|label|flags;..." to run other settings (default below).
# Outputs go to $AIR_HLOC_BENCH_DIR/wide (default build/bench/wide).
set -euo pipefail
source "$(dirname "$0")/env.sh"
BIN="${AIR_HLOC_BIN:-$AIR_HLOC_WS/devel/lib/air_hloc}"
ds="$1"
name=$(basename "$ds")
OUT="${AIR_HLOC_BENCH_DIR:-$AIR_HLOC_ROOT/build/bench}/wide"
mkdir -p "$OUT"
map="${2:-$OUT/$name.map}"
if [ ! -f "$map" ]; then
  /usr/bin/time -f "%e" -o "$OUT/$name.build_s" "$BIN/air_hloc_build_map" --dataset "$ds" \
      --out "$map" --threads 1 --quiet > "$OUT/$name.build.txt"
  "$BIN/air_hloc_calibrate" --map "$map" --trust-images "$ds" --threads 1 --quiet > "$OUT/$name.calibrate.txt"
fi
DEFAULT_ROWS="fixed10|fixed k=10|--mode fixed --k 10;"
DEFAULT_ROWS+="air10_d1|AIR k=10, escalation depth 1 (before)|--mode air --k 10 --escalation-depth 1;"
DEFAULT_ROWS+="air10_f2|AIR k=10, default: depth 2, no pose at k|--mode air --k 10;"
DEFAULT_ROWS+="air10_w3|AIR k=10, depth 3, weak poses too|--mode air --k 10 --escalation-depth 3 --escalate-weak-beyond-k;"
DEFAULT_ROWS+="fixed30|fixed k=30|--mode fixed --k 30"
IFS=';' read -ra rows <<< "${AIR_HLOC_WIDE_ROWS:-$DEFAULT_ROWS}"
labels=()
echo "load average at the start: $(cut -d' ' -f1-3 /proc/loadavg)" | tee "$OUT/$name.load"
for r in "${rows[@]}"; do
  IFS='|' read -r key label flags <<< "$r"
  # shellcheck disable=SC2086  # flags are words
  "$BIN/air_hloc_localise" --map "$map" --dataset "$ds" $flags --threads 1 \
      --out "$OUT/$name.$key.txt" --log "$OUT/$name.$key.csv" --quiet \
      > "$OUT/$name.$key.summary" 2> "$OUT/$name.$key.stderr"
  "$BIN/air_hloc_evaluate" --results "$OUT/$name.$key.txt" --dataset "$ds" \
      --per-query "$OUT/$name.$key.per_query.csv" > "$OUT/$name.$key.eval"
  labels+=("$name.$key=$label")
done
echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)" | tee -a "$OUT/$name.load"
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/wide_baseline_table.py" "$ds" "$OUT" "${labels[@]}"
