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
# The package as installed, run without the devel space (JUnit XML into the same folder).
bash "$AIR_HLOC_ROOT/scripts/install_space_check.sh" "$results/install_space"
/usr/bin/python3 "$AIR_HLOC_ROOT/scripts/test_summary.py" "$results"
