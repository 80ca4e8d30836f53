#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang with ASan + UBSan) and runs each for SECONDS
# (default 30) from a seed corpus this script generates (a tiny map made by the project's
# own tools, hloc and 7-Scenes text, serialised ROS messages). Prints one row per target:
# executions, executions per second, corpus size, crashes. Exits non-zero if any target
# found a crash, a leak, a timeout or ran out of memory (the input is kept as an artifact).
# With RESULTS_DIR, also writes one JUnit XML per target there (scripts/test.sh uses it).
#   usage: scripts/fuzz.sh [SECONDS] [RESULTS_DIR]
# The corpora persist in build/sanitize/fuzz_work/corpus between runs.
# AIR_HLOC_FUZZ_PARALLEL=1: all targets at once (same SECONDS each, less CPU each).
# AIR_HLOC_FUZZ_TARGETS="a b": only those targets.
set -euo pipefail
source "$(dirname "$0")/env.sh"
source "$AIR_HLOC_ROOT/scripts/sanitizer_build.sh"
seconds="${1:-30}"
results="${2:-}"
if [ -n "$results" ]; then mkdir -p "$results" && results="$(cd "$results" && pwd)"; fi
all_targets="map_file_fuzz hloc_io_fuzz seven_scenes_fuzz msg_conversion_fuzz node_options_fuzz"
# AIR_HLOC_FUZZ_TARGETS: a space-separated subset (default: all five).
read -r -a targets <<<"${AIR_HLOC_FUZZ_TARGETS:-$all_targets}"

bin="$AIR_HLOC_SANITIZE_DIR/fuzz"
tools="$AIR_HLOC_SANITIZE_DIR/bin"
work="$AIR_HLOC_SANITIZE_DIR/fuzz_work"
seeds="$work/seeds"
rm -rf "$seeds" "$work/artifacts" "$work/logs"
mkdir -p "$seeds" "$work/artifacts" "$work/logs" "$work/corpus"
if ! air_hloc_sanitizer_build "${targets[@]}" air_hloc_generate_scene air_hloc_build_map \
  >"$work/logs/build.log" 2>&1; then
  tail -40 "$work/logs/build.log"
  [ -z "$results" ] || /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" \
    "$results/fuzz_build.xml" fuzz build failed "$work/logs/build.log"
  echo "fuzz: the build failed (log: $work/logs/build.log)" >&2
  exit 1
fi
for t in $all_targets; do mkdir -p "$seeds/$t" "$work/corpus/$t"; done

# --- Seeds -------------------------------------------------------------------------------
# Maps: a 3-image scene at 160 x 120, one map per descriptor precision and one with PCA; the
# first byte of a map_file_fuzz input picks the load mode (bit 0 mmap, bit 1 checksum).
ASAN_OPTIONS=detect_leaks=0 "$tools/air_hloc_generate_scene" --out "$work/scene" --seed 5 \
  --width 160 --height 120 --focal 130 --db-sequences 1 --db-frames-per-seq 3 \
  --query-sequences 1 --query-frames-per-seq 1 >"$work/logs/scene.log" 2>&1
for variant in float32 float16 uint8 pca; do
  args=(--precision "$variant")
  [ "$variant" = pca ] && args=(--precision float16 --vlad-pca 2)
  ASAN_OPTIONS=detect_leaks=0 "$tools/air_hloc_build_map" --dataset "$work/scene" \
    --out "$work/$variant.map" --max-keypoints 24 --vlad-clusters 4 --threads 1 --quiet \
    "${args[@]}" >"$work/logs/map_$variant.log" 2>&1
  for mode in 0 1 2 3; do
    { printf "\\x0$mode"; cat "$work/$variant.map"; } >"$seeds/map_file_fuzz/${variant}_$mode"
  done
done
# hloc query lists and results (one file, both parsers read it).
s="$seeds/hloc_io_fuzz"
printf 'query/a.jpg PINHOLE 640 480 500 501 320 240\n' >"$s/pinhole"
printf '# c\nq/b.png SIMPLE_RADIAL 320 240 300 160 120 0.01\nq/c.png OPENCV 64 48 50 50 32 24 0.1 0.01 0 0\n' >"$s/models"
printf 'q/a.jpg 1 0 0 0 0.5 -1 2\nq/b.jpg 0.7071 0 0.7071 0 1e-3 4 5\n' >"$s/results"
printf 'q/a.jpg SIMPLE_PINHOLE 10 10 5 5 5\n' >"$s/simple"
# 7-Scenes pose matrices and intrinsics, and NVM models.
s="$seeds/seven_scenes_fuzz"
printf '1 0 0 0.5\n0 1 0 -1\n0 0 1 2\n0 0 0 1\n' >"$s/pose"
printf '0.36 -0.93 0 1e-2\t\n0.93 0.36 0 3\n0 0 1 -4\n0 0 0 1\n' >"$s/rotated"
printf '# width height fx fy cx cy\n640 480 585 585 320 240\n' >"$s/intrinsics"
printf 'sequence12' >"$s/sequence"
# Cambridge's VisualSFM model (NVM_V3 cameras).
printf 'NVM_V3\n\n2\nseq1/frame00001.jpg 1670.5 0.9937 0.1 -0.05 0.02 1 2 3 -0.01 0\nseq1/frame00002.jpg 1671 1 0 0 0 0 0 0 0 0\n\n0\n' >"$s/nvm"
printf 'NVM_V3 FixedK 500 320 510 240 0\n1\na.jpg 500 1 0 0 0 0 0 0 0 0\n' >"$s/nvm_fixedk"
# ROS messages, serialised by genpy (uint16 Image length, Image, CameraInfo).
/usr/bin/python3 - "$seeds/msg_conversion_fuzz" <<'PY'
import io, struct, sys
from sensor_msgs.msg import CameraInfo, Image

def info(w, h, d=(0, 0, 0, 0, 0), model="plumb_bob"):
    m = CameraInfo(width=w, height=h, distortion_model=model, D=list(d))
    m.K = [w, 0, w / 2, 0, w, h / 2, 0, 0, 1]
    m.R = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    m.P = [w, 0, w / 2, 0, 0, w, h / 2, 0, 0, 0, 1, 0]
    return m

def write(name, image, camera_info):
    a, b = io.BytesIO(), io.BytesIO()
    image.serialize(a)
    camera_info.serialize(b)
    with open(f"{sys.argv[1]}/{name}", "wb") as f:
        f.write(struct.pack("<H", len(a.getvalue())) + a.getvalue() + b.getvalue())

for enc, ch in [("mono8", 1), ("bgr8", 3), ("rgba8", 4), ("bayer_rggb8", 1), ("8UC3", 3),
                ("16UC1", 2), ("32FC1", 4)]:
    w, h = 6, 4
    img = Image(height=h, width=w, encoding=enc, step=w * ch, data=bytes(range(w * h * ch)))
    write(enc, img, info(w, h))
img = Image(height=4, width=6, encoding="bgr8", step=18, data=bytes(72))
write("mismatch", img, info(8, 4, d=(0.1, -0.05, 0.001, 0, 0.2)))
write("equidistant", img, info(6, 4, d=(0.1, 0, 0, 0), model="equidistant"))
PY
# Parameter dictionaries: the target builds them from raw bytes.
for i in 1 2 3 4; do head -c $((32 * i)) /dev/urandom >"$seeds/node_options_fuzz/random_$i"; done
printf '' >"$seeds/node_options_fuzz/empty"

# --- Runs --------------------------------------------------------------------------------
stat() { grep -o "$1: *[0-9]*" "$2" | tail -1 | grep -o '[0-9]*$' || echo 0; }
report="$work/report.md"
{
  echo "| target | seconds | executions | exec/s | corpus files | corpus KiB | peak RSS MiB | result |"
  echo "|---|---|---|---|---|---|---|---|"
} >"$report"
# One target: its exit status goes to logs/$t.status, its row is added by report_row.
run_target() {
  local t="$1" start status=passed
  start=$(date +%s)
  "$bin/$t" -max_total_time="$seconds" -timeout=25 -rss_limit_mb=2560 -print_final_stats=1 \
    -artifact_prefix="$work/artifacts/$t-" "$work/corpus/$t" "$seeds/$t" \
    >"$work/logs/$t.log" 2>&1 || status=failed
  echo "$status $(($(date +%s) - start))" >"$work/logs/$t.status"
}
report_row() {
  local t="$1" log="$work/logs/$1.log" status elapsed result="0 crashes"
  read -r status elapsed <"$work/logs/$t.status"
  if [ "$status" = failed ]; then
    failed=1
    result="FAILED: $(find "$work/artifacts" -name "$t-*" -printf '%f ' | head -c 200)"
  fi
  echo "| $t | $elapsed | $(stat stat::number_of_executed_units "$log") |" \
    "$(stat stat::average_exec_per_sec "$log") | $(find "$work/corpus/$t" -type f | wc -l) |" \
    "$(du -sk "$work/corpus/$t" | cut -f1) | $(stat stat::peak_rss_mb "$log") | $result |" \
    >>"$report"
  if [ -n "$results" ]; then
    /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" "$results/fuzz_$t.xml" fuzz "$t" \
      "$status" "$log" "$elapsed"
  fi
}
# AIR_HLOC_FUZZ_PARALLEL=1 runs the targets at the same time (each still for SECONDS).
failed=0
if [ "${AIR_HLOC_FUZZ_PARALLEL:-0}" = 1 ]; then
  pids=()
  for t in "${targets[@]}"; do run_target "$t" & pids+=($!); done
  for pid in "${pids[@]}"; do wait "$pid"; done
else
  for t in "${targets[@]}"; do run_target "$t"; done
fi
for t in "${targets[@]}"; do report_row "$t"; done
cat "$report"
if [ "$failed" != 0 ]; then
  echo "fuzz: findings; inputs in $work/artifacts, logs in $work/logs" >&2
  exit 1
fi
