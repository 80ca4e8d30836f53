#!/usr/bin/env bash
# Checks the lock annotations (include/air_hloc/util/mutex.h) of the files that take locks
# with clang's thread-safety analysis. The plain build compiles the core with GCC, which
# ignores the annotations; the ROS layer is never built with clang otherwise.
#   usage: scripts/check_thread_safety.sh [RESULTS_DIR]   (RESULTS_DIR: JUnit XML for test.sh)
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$AIR_HLOC_ROOT"
results="${1:-}"
files=(src/ros/node.cc src/ros/node_controls.cc src/ros/node_start.cc src/ros/tf_bridge.cc
  src/core/features/onnx_features.cc)
# Generated message headers live in the catkin devel space.
includes=(-Iinclude -I"$AIR_HLOC_WS/devel/include" -I/usr/include/opencv4 -I/usr/include/eigen3)
log=$(mktemp)
status=0
if clang++-14 -fsyntax-only -std=c++17 -Wthread-safety -Werror=thread-safety "${includes[@]}" \
  "${files[@]}" >"$log" 2>&1; then
  echo "thread safety: ${#files[@]} files clean"
else
  status=1
  cat "$log"
  echo "thread safety: clang's analysis failed" >&2
fi
if [ -n "$results" ]; then
  mkdir -p "$results"
  outcome=passed
  [ $status = 0 ] || outcome=failed
  /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" "$results/thread_safety.xml" lint \
    thread_safety "$outcome" "$log"
fi
rm -f "$log"
exit $status
