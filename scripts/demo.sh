#!/usr/bin/env bash
# The main job on the built-in demo: install, build, generate a scene, build a map,
# localise the queries with fixed k and with AIR, report accuracy, retrieved ratio and
# per-stage timings, then replay the queries as a rosbag through the ROS node.
set -euo pipefail
source "$(dirname "$0")/env.sh"
[ "${AIR_HLOC_SKIP_INSTALL:-0}" = 1 ] || "$AIR_HLOC_ROOT/scripts/install_deps.sh"
air_hloc_build
air_hloc_source
BIN="$AIR_HLOC_WS/devel/lib/air_hloc"
OUT="${AIR_HLOC_DEMO_DIR:-$AIR_HLOC_ROOT/build/demo}"
mkdir -p "$OUT"

echo "== 1. Generate a demo scene ($OUT/scene)"
[ -f "$OUT/scene/TestSplit.txt" ] || "$BIN/air_hloc_generate_scene" --out "$OUT/scene" --seed 1

echo "== 2. Build the map"
"$BIN/air_hloc_build_map" --dataset "$OUT/scene" --out "$OUT/demo.map"
echo "== 2b. Calibrate AIR's thresholds and the trust model (held-out mapping images, blurred and darkened copies of them; no query ground truth)"
"$BIN/air_hloc_calibrate" --map "$OUT/demo.map" --trust-images "$OUT/scene" --quiet

for mode in fixed air; do
  echo "== 3. Localise the queries: $mode, k=10"
  "$BIN/air_hloc_localise" --map "$OUT/demo.map" --dataset "$OUT/scene" --mode "$mode" --k 10 \
      --out "$OUT/results_$mode.txt" --log "$OUT/log_$mode.csv" --quiet
  echo "== 4. Evaluate: $mode"
  "$BIN/air_hloc_evaluate" --results "$OUT/results_$mode.txt" --dataset "$OUT/scene"
done

if [ -x "$AIR_HLOC_ROOT/scripts/replay_demo.sh" ]; then
  echo "== 5. ROS: replay the queries as a rosbag through air_hloc_node"
  "$AIR_HLOC_ROOT/scripts/replay_demo.sh" "$OUT/scene" "$OUT/demo.map" "$OUT"
fi
