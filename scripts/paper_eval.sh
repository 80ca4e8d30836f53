#!/usr/bin/env bash
# The paper's evaluation on one dataset (issue 4):
#   scripts/paper_eval.sh DATASET OUTDIR
# 1. builds the map (OUTDIR/map.bin) unless it exists or AIR_HLOC_MAP names one,
# 2. calibrates AIR's thresholds on it (pseudo-queries, no ground truth) -- first, so that
#    the sweep's AIR rows use the calibrated thresholds,
# 3. runs air_hloc_sweep (HLoc k, AIR k and its extensions, a threshold grid; CSVs, timings),
# 4. writes OUTDIR/report.md and the plots with scripts/paper_eval.py.
# Binaries: $AIR_HLOC_BIN, else the catkin devel folder build/ws/devel/lib/air_hloc.
# Knobs (environment): AIR_HLOC_MAP (existing map; calibrated into OUTDIR/calibrated.map,
# the original is not touched), AIR_HLOC_THREADS (default 1), AIR_HLOC_TIMING_QUERIES
# (default -1: all), AIR_HLOC_PSEUDO_QUERIES (default 200), AIR_HLOC_SWEEP_ARGS and
# AIR_HLOC_CALIBRATE_ARGS (extra flags), AIR_HLOC_SKIP_CALIBRATION=1.
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 DATASET OUTDIR" >&2
  exit 2
fi
DATASET="$1"
OUT="$2"
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
BIN="${AIR_HLOC_BIN:-$ROOT/build/ws/devel/lib/air_hloc}"
THREADS="${AIR_HLOC_THREADS:-1}"
for tool in air_hloc_build_map air_hloc_calibrate air_hloc_sweep; do
  if [ ! -x "$BIN/$tool" ]; then
    echo "$0: error: $BIN/$tool not found: build first (scripts/build.sh) or set AIR_HLOC_BIN" >&2
    exit 1
  fi
done
if [ ! -f "$DATASET/TestSplit.txt" ]; then
  echo "$0: error: $DATASET is not a 7-Scenes-layout dataset (no TestSplit.txt)" >&2
  exit 1
fi
mkdir -p "$OUT"

if [ -n "${AIR_HLOC_MAP:-}" ]; then
  SOURCE_MAP="$AIR_HLOC_MAP"
  MAP="$OUT/calibrated.map"
else
  SOURCE_MAP="$OUT/map.bin"
  MAP="$SOURCE_MAP"
  if [ ! -f "$SOURCE_MAP" ]; then
    echo "== build the map: $SOURCE_MAP"
    "$BIN/air_hloc_build_map" --dataset "$DATASET" --out "$SOURCE_MAP" --threads "$THREADS" --quiet
  fi
fi

CAL_ARGS=()
if [ "${AIR_HLOC_SKIP_CALIBRATION:-0}" != 1 ]; then
  echo "== calibrate AIR's thresholds (pseudo-queries)"
  # shellcheck disable=SC2086
  "$BIN/air_hloc_calibrate" --map "$SOURCE_MAP" --out "$MAP" --quiet --threads "$THREADS" \
      --pseudo-queries "${AIR_HLOC_PSEUDO_QUERIES:-200}" \
      --observations "$OUT/calibration_observations.csv" ${AIR_HLOC_CALIBRATE_ARGS:-} \
      | tee "$OUT/calibration.txt"
  CAL_ARGS=(--calibration-observations "$OUT/calibration_observations.csv"
            --calibration-log "$OUT/calibration.txt")
else
  MAP="$SOURCE_MAP"
fi

echo "== sweep (HLoc k, AIR k and its extensions, threshold grid)"
# shellcheck disable=SC2086
"$BIN/air_hloc_sweep" --map "$MAP" --dataset "$DATASET" --out "$OUT" --quiet \
    --threads "$THREADS" --timing-queries "${AIR_HLOC_TIMING_QUERIES:--1}" \
    ${AIR_HLOC_SWEEP_ARGS:-}

echo "== report"
/usr/bin/python3 "$ROOT/scripts/paper_eval.py" "$OUT" "${CAL_ARGS[@]}"
