#!/usr/bin/env bash
# Resident memory of air_hloc_node with a map, memory-mapped and fully loaded: replays a
# dataset's query sequences as a bag (scripts/replay_demo.sh's set-up, real time) through the
# node, and samples the node's /proc/PID/status twice a second. Prints a Markdown table:
# RSS once the map is loaded (service up), at the end of the replay, and the peak (VmHWM).
#   scripts/node_memory.sh DATASET MAP OUT_DIR
# Runs its own roscore on a free port.
set -euo pipefail
source "$(dirname "$0")/env.sh"
air_hloc_replay_args "$@"
air_hloc_source
BIN="$AIR_HLOC_WS/devel/lib/air_hloc"
[ -f "$OUT/memory.bag" ] || "$BIN/air_hloc_make_bag" --dataset "$DATASET" \
  --out "$OUT/memory.bag" --rate 4 --drift 0.01 --seed 1 >/dev/null

LAUNCH_PID=""
ROSCORE_PID=""
trap air_hloc_stop_ros EXIT
air_hloc_start_roscore "$OUT/memory_roscore.log"
service_up() {
  /usr/bin/python3 -c "
import sys, rosgraph.masterapi as m
try:
    m.Master('/node_memory').lookupService('/air_hloc/relocalise'); sys.exit(0)
except Exception:
    sys.exit(1)"
}
kb() { awk -v k="$1:" '$1 == k {print $2}' "/proc/$2/status"; }
mb() { awk '{printf "%.0f", $1 / 1024}' <<<"$1"; }

echo "| map load | RSS, map loaded (MB) | RssAnon / RssFile then (MB) | RSS, end of replay (MB) | RssAnon / RssFile then (MB) | peak VmHWM (MB) | frames localised |"
echo "|---|---|---|---|---|---|---|"
for mmap in true false; do
  config="$OUT/memory_mmap_$mmap.yaml"
  sed "s/^map_mmap: .*/map_mmap: $mmap/" "$AIR_HLOC_ROOT/config/air_hloc.yaml" >"$config"
  # Its own session: roslaunch signals its process group when it shuts down.
  setsid roslaunch air_hloc replay.launch bag:="$OUT/memory.bag" map:="$MAP" config:="$config" \
    required:=false record:="$OUT/memory_$mmap.bag" >"$OUT/memory_launch_$mmap.log" 2>&1 &
  LAUNCH_PID=$!
  pid=""
  for _ in $(seq 600); do
    pid="$( (ps -o pid=,comm= --ppid "$LAUNCH_PID" || true) | awk '$2 == "air_hloc_node" {print $1}')"
    [ -n "$pid" ] && break
    sleep 0.2
  done
  [ -n "$pid" ] || { echo "no air_hloc_node under roslaunch $LAUNCH_PID" >&2; exit 1; }
  for _ in $(seq 1200); do service_up && break; sleep 0.25; done
  sleep 0.5
  loaded="$(kb VmRSS "$pid")" anon="$(kb RssAnon "$pid")" file="$(kb RssFile "$pid")"
  # The player ends with the bag; sample the node until then.
  last="$loaded" hwm=0
  while (ps -o comm= --ppid "$LAUNCH_PID" || true) | grep -q '^play$'; do
    last="$(kb VmRSS "$pid")"
    hwm="$(kb VmHWM "$pid")"
    sleep 0.5
  done
  sleep 2
  last="$(kb VmRSS "$pid")" hwm="$(kb VmHWM "$pid")"
  last_anon="$(kb RssAnon "$pid")" last_file="$(kb RssFile "$pid")"
  kill -TERM "$LAUNCH_PID"  # a background job of a script ignores SIGINT
  wait "$LAUNCH_PID" || true
  LAUNCH_PID=""
  localised="$(/usr/bin/python3 - "$OUT/memory_$mmap.bag" <<'EOF'
import sys, rosbag
n = ok = 0
for _, msg, _ in rosbag.Bag(sys.argv[1]).read_messages(topics=["/air_hloc/result"]):
    n += 1
    ok += bool(msg.success)
print(f"{ok} / {n}")
EOF
)" || localised="?"
  label="mmap (map_mmap: true)"
  [ $mmap = false ] && label="full copy (map_mmap: false)"
  echo "| $label | $(mb "$loaded") | $(mb "$anon") / $(mb "$file") | $(mb "$last") | $(mb "$last_anon") / $(mb "$last_file") | $(mb "$hwm") | $localised |"
done
