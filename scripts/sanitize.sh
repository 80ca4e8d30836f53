#!/usr/bin/env bash
# Builds the core gtests with ASan + UBSan (clang, the build scripts/fuzz.sh uses) and runs
# them. Any sanitizer report (memory error, leak, undefined behaviour) aborts its binary,
# which counts as a failure. With RESULTS_DIR, writes the gtests' JUnit XML there, plus a
# failed case for each binary that did not exit cleanly (scripts/test.sh uses it).
#   usage: scripts/sanitize.sh [RESULTS_DIR]
set -euo pipefail
source "$(dirname "$0")/env.sh"
source "$AIR_HLOC_ROOT/scripts/sanitizer_build.sh"
results="${1:-$AIR_HLOC_SANITIZE_DIR/test_results}"
mkdir -p "$results"
results="$(cd "$results" && pwd)"
# Every gtest of the plain (catkin-free) build: the core and the command-line tools.
mapfile -t tests < <(air_hloc_sanitizer_gtests)
if [ ${#tests[@]} -eq 0 ]; then
  echo "sanitize: no gtests found (configure log: $AIR_HLOC_SANITIZE_DIR/configure.log)" >&2
  exit 1
fi
# AIR_HLOC_SANITIZE_SET=quick (what scripts/test.sh, and so CI, runs): the binaries whose
# instrumented runs take seconds, so that CI stays within its time budget; the full set is a
# separate run recorded in docs/reliability.md.
if [ "${AIR_HLOC_SANITIZE_SET:-all}" = quick ]; then
  tests=(parallel_test rigid3_test camera_test seven_scenes_test)
fi
logs="$AIR_HLOC_SANITIZE_DIR/sanitize_logs"
mkdir -p "$logs"
if ! air_hloc_sanitizer_build "${tests[@]}" >"$logs/build.log" 2>&1; then
  tail -40 "$logs/build.log"
  /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" "$results/sanitize_build.xml" \
    sanitize build failed "$logs/build.log"
  echo "sanitize: the sanitizer build failed (log: $logs/build.log)" >&2
  exit 1
fi
failed=()
for t in "${tests[@]}"; do
  start=$(date +%s)
  rm -f "$results/sanitize_$t.xml"
  if (cd "$AIR_HLOC_SANITIZE_DIR" && "./$t" --gtest_output="xml:$results/sanitize_$t.xml") \
    >"$logs/$t.log" 2>&1; then
    echo "sanitize: $t passed ($(($(date +%s) - start)) s)"
  else
    echo "sanitize: $t FAILED ($(($(date +%s) - start)) s), log: $logs/$t.log"
    tail -30 "$logs/$t.log"
    failed+=("$t")
    /usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" "$results/sanitize_${t}_exit.xml" \
      sanitize "$t" failed "$logs/$t.log" "$(($(date +%s) - start))"
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "sanitize: ${#failed[@]} binaries failed: ${failed[*]}" >&2
  exit 1
fi
echo "sanitize: all ${#tests[@]} gtest binaries clean"
