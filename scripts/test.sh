#!/usr/bin/env bash
# Installs, builds, runs every test (gtests and rostests) and ends with "N passed, M failed".
set -euo pipefail
source "$(dirname "$0")/env.sh"
[ "${AIR_HLOC_SKIP_INSTALL:-0}" = 1 ] || "$AIR_HLOC_ROOT/scripts/install_deps.sh"
air_hloc_build
results="$AIR_HLOC_WS/build/test_results/air_hloc"
rm -rf "$results"
# Build the test binaries in parallel, then run them one at a time (rostests start their
# own masters, and timings inside tests stay sane). run_tests writes one JUnit XML per test
# binary / rostest and does not fail on test failures: the summary does.
air_hloc_build tests
air_hloc_build run_tests -j1 || true
# Static checks: clang's lock analysis of the files that take locks.
bash "$AIR_HLOC_ROOT/scripts/check_thread_safety.sh" "$results/lint" || true
# The package as installed, run without the devel space (JUnit XML into the same folder).
bash "$AIR_HLOC_ROOT/scripts/install_space_check.sh" "$results/install_space"
# aarch64 smoke: the SIMD kernels (float16 codec, matcher) and their gtests cross-compiled
# and run under qemu; its gtest XML, or one failed case if it did not get that far.
mkdir -p "$results/aarch64"
if bash "$AIR_HLOC_ROOT/scripts/check_aarch64.sh" --smoke >"$results/aarch64/smoke.log" 2>&1; then
  cp "$AIR_HLOC_ROOT"/build/aarch64-smoke/test_results/*.xml "$results/aarch64/"
else
  tail -20 "$results/aarch64/smoke.log"
  printf '%s\n' '<?xml version="1.0" encoding="utf-8"?>' \
    '<testsuite name="aarch64_smoke" tests="1" failures="1"><testcase classname="aarch64"' \
    ' name="smoke"><failure message="scripts/check_aarch64.sh --smoke failed"/></testcase></testsuite>' \
    >"$results/aarch64/smoke.xml"
fi
# The core gtests under ASan + UBSan, then each fuzz target for 30 s (clang builds outside
# catkin); their outcomes are JUnit XML in the same folder, so the summary counts them.
# AIR_HLOC_SANITIZE_TESTS=0 skips both (a quick local run).
if [ "${AIR_HLOC_SANITIZE_TESTS:-1}" = 1 ]; then
  AIR_HLOC_SANITIZE_SET="${AIR_HLOC_SANITIZE_SET:-quick}" \
    bash "$AIR_HLOC_ROOT/scripts/sanitize.sh" "$results/sanitize" || true
  bash "$AIR_HLOC_ROOT/scripts/fuzz.sh" "${AIR_HLOC_FUZZ_SECONDS:-30}" "$results/fuzz" || true
fi
# No function in src/ or include/ over 120 lines (the scanner checks itself on made-up
# code first, so that a scanner that finds nothing fails).
mkdir -p "$results/style"
style_log="$results/style/function_length.log"
style_status=passed
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/check_function_length.py" --self-test >"$style_log" 2>&1 ||
  { style_status=failed; tail -20 "$style_log"; }
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/junit_case.py" "$results/style/function_length.xml" \
  style function_length "$style_status" "$style_log"
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/test_summary.py" "$results"
