#!/usr/bin/env bash
# Installs the package (catkin_make install) into a temporary prefix and runs it from there,
# with the source tree's devel space not sourced: the package is found in the install space,
# the demo's localise step runs on the rostest fixtures, and a rostest replays the fixture
# bag through the installed node and launch file (rostest's publishtest waits for ~pose).
# Needs the fixtures (scripts/test.sh builds them with the tests). Writes JUnit XML into
# RESULTS_DIR; exits 0 even on failure (the summary counts the failures).
#   scripts/install_space_check.sh RESULTS_DIR
set -uo pipefail
source "$(dirname "$0")/env.sh"
RESULTS="$1"
mkdir -p "$RESULTS"
FIXTURES="$AIR_HLOC_WS/build/air_hloc/test_fixtures"
PREFIX="$(mktemp -d "${TMPDIR:-/tmp}/air_hloc_install.XXXXXX")"
LOG="$RESULTS/install_space.log"
: >"$LOG"
cases=()
failures=0

# record NAME SECONDS STATUS MESSAGE: one JUnit test case.
record() {
  local body=""
  if [ "$3" != 0 ]; then
    failures=$((failures + 1))
    body="<failure message=\"$(sed 's/&/\&amp;/g; s/</\&lt;/g; s/"/\&quot;/g' <<<"$4")\"/>"
  fi
  cases+=("<testcase classname=\"install_space\" name=\"$1\" time=\"$2\">$body</testcase>")
  echo "install_space: $1: $([ "$3" = 0 ] && echo ok || echo "FAILED: $4")"
}

# step NAME COMMAND...: runs it, output to the log, and records it.
step() {
  local name="$1" t0 rc
  shift
  t0=$(date +%s)
  echo "== $name: $*" >>"$LOG"
  "$@" >>"$LOG" 2>&1
  rc=$?
  record "$name" $(($(date +%s) - t0)) $rc "exit code $rc (see $LOG)"
  return $rc
}

# A clean environment: only the install space's setup, no devel space, no source tree.
in_install_space() {
  env -i HOME="$HOME" PATH=/usr/bin:/bin TMPDIR="${TMPDIR:-/tmp}" ROS_HOME="$ROS_HOME" \
    ROS_LOG_DIR="$ROS_LOG_DIR" PREFIX="$PREFIX" FIXTURES="$FIXTURES" RESULTS="$RESULTS" \
    AIR_HLOC_ROOT="$AIR_HLOC_ROOT" \
    bash -c 'set -eo pipefail; source "$PREFIX/setup.bash"; set -u; '"$1"
}

if step install air_hloc_build -DCMAKE_INSTALL_PREFIX="$PREFIX" install; then
  step found_in_install_space in_install_space '
    found="$(rospack find air_hloc)"; echo "rospack find air_hloc: $found"
    [ "$found" = "$PREFIX/share/air_hloc" ]
    case ":${LD_LIBRARY_PATH:-}:${CMAKE_PREFIX_PATH:-}:${ROS_PACKAGE_PATH:-}:" in
      *devel*) echo "a devel space is on a path"; exit 1 ;; esac'
  step localise_from_install_space in_install_space '
    bin="$PREFIX/lib/air_hloc"; out="$(mktemp -d)"
    ldd "$bin/air_hloc_localise" >"$out/ldd.txt"
    grep "libair_hloc_core.so => $PREFIX/lib/" "$out/ldd.txt"
    "$bin/air_hloc_localise" --map "$FIXTURES/fixture.map" --dataset "$FIXTURES/scene" \
      --mode air --k 10 --out "$out/results.txt" --quiet
    "$bin/air_hloc_evaluate" --results "$out/results.txt" --dataset "$FIXTURES/scene" |
      tee "$out/eval.txt"
    # Most of the fixture queries must be localised (the same scene localises in the gtests).
    [ "$(wc -l < "$out/results.txt")" -ge 12 ]
    rm -rf "$out"'
  # The nodelet is declared to pluginlib from the install space, its library and the rviz
  # layout are there.
  step nodelet_in_install_space in_install_space '
    plugins="$(rospack plugins --attrib=plugin nodelet)"; echo "$plugins"
    grep -qx "air_hloc $PREFIX/share/air_hloc/nodelet_plugins.xml" <<<"$plugins"
    [ -f "$PREFIX/lib/libair_hloc_nodelet.so" ]
    [ -f "$PREFIX/share/air_hloc/rviz/air_hloc.rviz" ]'
  # roscore, the node, rosbag and rostest's checker all come from the installed package or
  # the system; the .test file itself is read from the source tree.
  # rostest's own XML goes to the prefix (its exit status is this case's result), so that
  # the case counts once.
  step rostest_from_install_space in_install_space '
    rostest --results-base-dir "$PREFIX/test_results" "$AIR_HLOC_ROOT/test/install_space.test" \
      fixtures:="$FIXTURES"'
fi

{
  echo '<?xml version="1.0" encoding="utf-8"?>'
  echo "<testsuite name=\"install_space\" tests=\"${#cases[@]}\" failures=\"$failures\">"
  printf '%s\n' "${cases[@]}"
  echo '</testsuite>'
} >"$RESULTS/install_space.xml"
rm -rf "$PREFIX"
exit 0
