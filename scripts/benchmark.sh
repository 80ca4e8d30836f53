#!/usr/bin/env bash
# Issue-2/4 benchmark on the shared datasets: map build time, size and load time; fixed k=10
# and AIR k=10 accuracy, retrieved ratio, pairs matched and per-stage median/p95 times, both
# on the whole machine and pinned to one core (taskset -c 0, one matching thread) as a
# stand-in for a busy Jetson. Run it on an otherwise idle machine for latency figures.
# Usage: scripts/benchmark.sh [DATASET_DIR ...]   (default: ../shared/datasets/{gallery,street})
# Optional: AIR_HLOC_WIDE_DATASET=DIR also runs the wide-baseline benchmark on DIR (a set
# rendered with queries far off the mapping paths; scripts/wide_baseline.sh, docs/benchmarks.md
# §14).
# Prints a Markdown table; maps and logs go to $AIR_HLOC_BENCH_DIR (default build/bench).
set -euo pipefail
source "$(dirname "$0")/env.sh"
BIN="${AIR_HLOC_BIN:-$AIR_HLOC_WS/devel/lib/air_hloc}"
OUT="${AIR_HLOC_BENCH_DIR:-$AIR_HLOC_ROOT/build/bench}"
mkdir -p "$OUT"
if [ $# -eq 0 ]; then
  set -- "$AIR_HLOC_ROOT/../shared/datasets/gallery" "$AIR_HLOC_ROOT/../shared/datasets/street"
fi
for ds in "$@"; do
  name=$(basename "$ds")
  map="$OUT/$name.map"
  if [ ! -f "$map" ] || [ "${AIR_HLOC_REBUILD:-0}" = 1 ]; then
    /usr/bin/time -f "%e" -o "$OUT/$name.build_s" "$BIN/air_hloc_build_map" --dataset "$ds" \
        --out "$map" --quiet > "$OUT/$name.build.txt"
    if [ -x "$BIN/air_hloc_calibrate" ]; then
      "$BIN/air_hloc_calibrate" --map "$map" --trust-images "$ds" > "$OUT/$name.calibrate.txt"
    fi
  fi
  for run in fixed air fixed_1core air_1core; do
    mode="${run%_1core}"
    pin=()
    threads=0
    if [ "$run" != "$mode" ]; then
      pin=(taskset -c 0)
      threads=1
    fi
    "${pin[@]}" "$BIN/air_hloc_localise" --map "$map" --dataset "$ds" --mode "$mode" --k 10 \
        --threads "$threads" --out "$OUT/$name.$run.txt" --log "$OUT/$name.$run.csv" --quiet \
        > "$OUT/$name.$run.summary" 2> "$OUT/$name.$run.stderr"
    "$BIN/air_hloc_evaluate" --results "$OUT/$name.$run.txt" --dataset "$ds" \
        --per-query "$OUT/$name.$run.per_query.csv" > "$OUT/$name.$run.eval"
  done
done
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/benchmark_table.py" "$OUT" "$@"
if [ -n "${AIR_HLOC_WIDE_DATASET:-}" ]; then
  AIR_HLOC_BENCH_DIR="$OUT" "$AIR_HLOC_ROOT/scripts/wide_baseline.sh" "$AIR_HLOC_WIDE_DATASET"
fi
