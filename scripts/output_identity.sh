#!/usr/bin/env bash
# Byte-identity check for refactors: records the outputs of one build's tools, then compares
# two recordings with cmp (timing columns cut from the logs first).
#   scripts/output_identity.sh record BIN_DIR OUT_DIR [MAP_DIR]
#   scripts/output_identity.sh compare REF_DIR NEW_DIR
# record localises gallery and street (fixed and AIR, k = 10), street's queries against
# gallery's map, runs a 24-query sweep, and generates, builds and calibrates a small scene.
# MAP_DIR holds gallery.map and street.map (default build/bench, from scripts/benchmark.sh).
# Both builds must share their flags: -march=native changes the last bits of every pose.
set -uo pipefail
source "$(dirname "$0")/env.sh"

record() {
  local bin=$1 out=$2 maps=${3:-$AIR_HLOC_ROOT/build/bench}
  local data="$AIR_HLOC_ROOT/../shared/datasets"
  mkdir -p "$out"
  run() {
    local name=$1
    shift
    "$bin/air_hloc_localise" "$@" --threads 2 --quiet --out "$out/$name.txt" \
      --log "$out/$name.csv" --covariance-out "$out/$name.cov" >"$out/$name.summary" \
      2>"$out/$name.stderr"
    echo "$name rc=$?"
  }
  run gallery_fixed --map "$maps/gallery.map" --dataset "$data/gallery" --mode fixed --k 10
  run gallery_air --map "$maps/gallery.map" --dataset "$data/gallery" --mode air --k 10
  run street_fixed --map "$maps/street.map" --dataset "$data/street" --mode fixed --k 10
  run street_air --map "$maps/street.map" --dataset "$data/street" --mode air --k 10
  run street_on_gallery --map "$maps/gallery.map" --dataset "$data/street" --mode air --k 10
  "$bin/air_hloc_sweep" --map "$maps/gallery.map" --dataset "$data/gallery" --out "$out/sweep" \
    --max-queries 24 --timing-queries 3 --threads 2 --quiet >"$out/sweep.summary" 2>&1
  echo "sweep rc=$?"
  "$bin/air_hloc_generate_scene" --out "$out/scene" --seed 7 >"$out/scene.log" 2>&1
  echo "scene rc=$?"
  "$bin/air_hloc_build_map" --dataset "$out/scene" --out "$out/scene.map" --threads 2 --quiet \
    >"$out/scene_build.log" 2>&1
  echo "build rc=$?"
  cp "$out/scene.map" "$out/scene_cal.map"
  "$bin/air_hloc_calibrate" --map "$out/scene_cal.map" --threads 2 >"$out/scene_cal.log" 2>&1
  echo "calibrate rc=$?"
  "$bin/air_hloc_localise" --map "$out/scene_cal.map" --dataset "$out/scene" --mode air \
    --threads 2 --quiet --out "$out/scene_air.txt" --log "$out/scene_air.csv" >/dev/null 2>&1
  echo "scene_air rc=$?"
}

# The columns that hold times (or counts derived from them) are cut before comparing.
strip_timings() {
  case "$1" in
  *.csv)
    case "$(head -1 "$1")" in
    *t_features_ms*) cut -d, -f1-8,13- "$1" ;;              # localise log
    *emulated_matching_ms*) cut -d, -f1-14 "$1" ;;          # sweep runs
    *match_ms*) cut -d, -f1-10 "$1" ;;                      # sweep pairs
    *features_ms*) cut -d, -f1-6,12 "$1" ;;                 # sweep timing
    key,value) grep -v seconds "$1" ;;                      # sweep meta
    *) cat "$1" ;;
    esac ;;
  *) cat "$1" ;;
  esac
}

compare() {
  local ref=$1 new=$2 bad=0 n=0
  while IFS= read -r f; do
    n=$((n + 1))
    if [ ! -f "$new/$f" ]; then
      echo "missing  $f"
      bad=1
    elif ! cmp -s <(strip_timings "$ref/$f") <(strip_timings "$new/$f"); then
      echo "differ   $f"
      bad=1
    fi
  done < <(cd "$ref" && find . -type f \( -name '*.txt' -o -name '*.csv' -o -name '*.cov' \
    -o -name '*.map' -o -name '*.png' \) | sort)
  [ $bad = 0 ] && echo "identical: $n files"
  return $bad
}

case "${1:-}" in
record) shift && record "$@" ;;
compare) shift && compare "$@" ;;
*) sed -n 2,9p "$0" && exit 2 ;;
esac
