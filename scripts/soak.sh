#!/usr/bin/env bash
# Soak and load test of air_hloc_node: a looping 30 Hz, 640 x 480 bag (generated scene,
# its map, air_hloc_make_bag) on simulated time, with concurrent ~relocalise calls (some
# with a k override) and a burst of bad frames every minute (scripts/soak_driver.py).
# Records RSS, threads and fds after warm-up and at the end, the delay image -> ~result
# (p50/p95/p99), dropped frames, service latency under saturation, and the shutdown time
# under load. Fails if RSS, threads or fds grow by 5 % or more, or shutdown takes 15 s.
#   usage: scripts/soak.sh [--minutes N] [--out DIR]   (default 10 minutes, build/soak)
# Needs the catkin build (scripts/build.sh). Runs its own roscore on a free port.
set -euo pipefail
minutes=10
out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "usage: $0 [--minutes N] [--out DIR]" >&2; exit 2 ;;
  esac
done
source "$(dirname "$0")/env.sh"
air_hloc_source
out="${out:-$AIR_HLOC_ROOT/build/soak}"
mkdir -p "$out"
out="$(realpath "$out")"
BIN="$AIR_HLOC_WS/devel/lib/air_hloc"
# Warm-up: the first minute, or a fifth of a short run.
warmup=$(/usr/bin/python3 -c "print(min(60.0, 12.0 * $minutes))")

if [ ! -f "$out/soak.bag" ]; then
  echo "-- generating a 640x480 scene, its map and a 30 Hz bag in $out"
  rm -rf "$out/scene"
  "$BIN/air_hloc_generate_scene" --out "$out/scene" --seed 11 --width 640 --height 480 \
    --focal 525 --db-sequences 2 --db-frames-per-seq 30 --query-sequences 1 \
    --query-frames-per-seq 150 >"$out/scene.log" 2>&1
  "$BIN/air_hloc_build_map" --dataset "$out/scene" --out "$out/soak.map" --quiet \
    >"$out/map.log" 2>&1
  "$BIN/air_hloc_make_bag" --dataset "$out/scene" --out "$out/soak.bag.tmp" --rate 30 \
    --drift 0.01 --seed 1 >"$out/bag.log" 2>&1
  mv "$out/soak.bag.tmp" "$out/soak.bag"
fi

LAUNCH_PID=""
ROSCORE_PID=""
trap air_hloc_stop_ros EXIT
air_hloc_start_roscore "$out/roscore.log"

echo "-- soaking for $minutes min (node log: $out/launch.log)"
roslaunch air_hloc replay.launch bag:="$out/soak.bag" map:="$out/soak.map" \
  play_args:="--loop" required:=false >"$out/launch.log" 2>&1 &
LAUNCH_PID=$!
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/wait_for_service.py" /air_hloc/relocalise 300 -- true
sleep 2  # the player starts after the node is ready
status=0
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/soak_driver.py" --minutes "$minutes" \
  --warmup "$warmup" --out "$out/soak.json" || status=$?
echo "-- summary in $out/soak.json"
exit "$status"
