#!/usr/bin/env bash
# Replays a dataset's query sequences as a rosbag through air_hloc_node and reports how far
# the corrected camera (map->odom->base_link->camera_optical through tf) is from the ground
# truth, next to the uncorrected, drifting VIO.
#
#   scripts/replay_demo.sh DATASET MAP OUT_DIR
#
# Environment: AIR_HLOC_REPLAY_RATE (rosbag play -r, default 1 = real time),
# AIR_HLOC_BAG_HZ (camera rate of the bag, default 4), AIR_HLOC_DRIFT (VIO drift per metre,
# default 0.01), AIR_HLOC_CONFIG (node parameters, default config/air_hloc.yaml).
# Runs its own roscore on a free port, so a running ROS system is not disturbed.
set -euo pipefail
source "$(dirname "$0")/env.sh"
air_hloc_replay_args "$@"
air_hloc_source
BIN="$AIR_HLOC_WS/devel/lib/air_hloc"
RATE="${AIR_HLOC_REPLAY_RATE:-1}"
HZ="${AIR_HLOC_BAG_HZ:-4}"
CONFIG="${AIR_HLOC_CONFIG:-$AIR_HLOC_ROOT/config/air_hloc.yaml}"

echo "-- writing the bag: query sequences of $DATASET at $HZ Hz, VIO drift ${AIR_HLOC_DRIFT:-0.01}/m"
"$BIN/air_hloc_make_bag" --dataset "$DATASET" --out "$OUT/replay.bag" --rate "$HZ" \
    --drift "${AIR_HLOC_DRIFT:-0.01}" --seed 1

LAUNCH_PID=""
ROSCORE_PID=""
trap air_hloc_stop_ros EXIT
rm -f "$OUT/replay_record.bag" "$OUT/replay_record.bag.active"
air_hloc_start_roscore "$OUT/replay_roscore.log"

echo "-- replaying at ${RATE}x through air_hloc_node (log: $OUT/replay_launch.log)"
roslaunch air_hloc replay.launch bag:="$OUT/replay.bag" map:="$MAP" config:="$CONFIG" \
    rate:="$RATE" record:="$OUT/replay_record.bag" required:=false > "$OUT/replay_launch.log" 2>&1 &
LAUNCH_PID=$!
# The player exits at the end of the bag; the node and the recorder keep running.
node_running() {
  /usr/bin/python3 -c "
import sys, rosgraph.masterapi as m
try:
    m.Master('/replay_demo').lookupNode('$1'); sys.exit(0)
except Exception:
    sys.exit(1)"
}
launch_alive() {
  kill -0 "$LAUNCH_PID" 2>/dev/null || {
    echo "roslaunch ended early, see $OUT/replay_launch.log:" >&2
    tail -5 "$OUT/replay_launch.log" >&2
    LAUNCH_PID=""
    exit 1
  }
}
for _ in $(seq 600); do launch_alive; node_running /player && break; sleep 0.5; done
while node_running /player; do launch_alive; sleep 1; done
sleep 3  # the frame in hand and the last corrections
kill -INT "$LAUNCH_PID"
wait "$LAUNCH_PID" || true
LAUNCH_PID=""

/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/replay_report.py" --bag "$OUT/replay_record.bag" \
    --ground-truth "$OUT/replay.ground_truth.csv" --json "$OUT/replay_report.json"
