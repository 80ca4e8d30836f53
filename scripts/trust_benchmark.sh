#!/usr/bin/env bash
# Trust benchmark (out-of-map rejection, covariance consistency, the pose prior) on the shared
# datasets. Needs gallery.map and street.map in MAP_DIR, built and calibrated as
# scripts/benchmark.sh does (air_hloc_build_map, then air_hloc_calibrate, which fits the trust
# model). For every map M and query set Q of {gallery, street}, air_hloc_localise --mode air
# --k 10 runs with the map's trust model; Q != M are out-of-map queries (every published pose
# is wrong; what --no-trust would publish is read from the log: the poses rejected by the
# in-map score alone), Q = M the in-map ones, evaluated with NEES, and run again with
# --no-trust and with a simulated VIO prior (--sim-prior: the previous query frame's true
# pose plus noise; see air_hloc_localise --help). The prior as evidence (trust_prior_support):
# in-map queries with a tight prior at their own true pose plus noise (AIR_HLOC_SIM_SUPPORT,
# default 0.1 m, 1 deg), without and with re-ranking; out-of-map queries with the same prior
# along the map's own query path (a robot that believes it is on that path while it sees
# another place: scripts/dataset_truth.py).
# Usage: scripts/trust_benchmark.sh MAP_DIR [OUT_DIR]   (OUT_DIR default MAP_DIR/trust)
#   AIR_HLOC_TRUST_FLAGS: more air_hloc_localise flags for every run (e.g. the options the
#   maps were calibrated with).
# Prints Markdown tables (scripts/trust_table.py).
set -euo pipefail
source "$(dirname "$0")/env.sh"
BIN="${AIR_HLOC_BIN:-$AIR_HLOC_WS/devel/lib/air_hloc}"
MAPS="${1:?usage: trust_benchmark.sh MAP_DIR [OUT_DIR]}"
OUT="${2:-$MAPS/trust}"
DATA="${AIR_HLOC_DATASETS:-$AIR_HLOC_ROOT/../shared/datasets}"
PRIOR="${AIR_HLOC_SIM_PRIOR:-0.3,5}"
SUPPORT="--sim-prior ${AIR_HLOC_SIM_SUPPORT:-0.1,1} --sim-prior-current"
mkdir -p "$OUT"
for d in gallery street; do
  /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/dataset_truth.py" "$DATA/$d" "$OUT/$d.truth.txt"
done
run() {  # map queries label [extra flags...]
  local map=$1 q=$2 label=$3
  shift 3
  # shellcheck disable=SC2086  # AIR_HLOC_TRUST_FLAGS are words
  "$BIN/air_hloc_localise" --map "$MAPS/$map.map" --dataset "$DATA/$q" --mode air --k 10 \
      --threads "${AIR_HLOC_THREADS:-1}" --out "$OUT/$map.$q.$label.txt" --log "$OUT/$map.$q.$label.csv" \
      --covariance-out "$OUT/$map.$q.$label.cov" --quiet ${AIR_HLOC_TRUST_FLAGS:-} "$@" \
      > "$OUT/$map.$q.$label.summary"
  if [ "$map" = "$q" ]; then
    "$BIN/air_hloc_evaluate" --results "$OUT/$map.$q.$label.txt" --dataset "$DATA/$q" \
        --per-query "$OUT/$map.$q.$label.per_query.csv" \
        --covariances "$OUT/$map.$q.$label.cov" > "$OUT/$map.$q.$label.eval"
  fi
}
for map in gallery street; do
  for q in gallery street; do
    run "$map" "$q" trust
    if [ "$map" = "$q" ]; then
      run "$map" "$q" notrust --no-trust
      run "$map" "$q" prior --sim-prior "$PRIOR"
      along=()
    else
      along=(--sim-prior-poses "$OUT/$map.truth.txt")
    fi
    # shellcheck disable=SC2086  # SUPPORT is words
    run "$map" "$q" support $SUPPORT --sim-prior-no-rerank "${along[@]}"
    # shellcheck disable=SC2086
    run "$map" "$q" support_rerank $SUPPORT "${along[@]}"
  done
done
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/trust_table.py" "$OUT"
