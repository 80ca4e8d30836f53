# Sourced by scripts/fuzz.sh and scripts/sanitize.sh: one plain CMake build (no catkin) of
# the core, its gtests and the fuzz targets with clang, ASan, UBSan and libFuzzer's coverage
# instrumentation, shared by both scripts. -O1 with line tables: readable reports, quick
# to compile; Eigen's assertions stay on (no NDEBUG) and catch out-of-range indices.
AIR_HLOC_SANITIZE_DIR="${AIR_HLOC_SANITIZE_DIR:-$AIR_HLOC_ROOT/build/sanitize}"
# Any finding aborts with a report; leaks are findings too.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1:strict_string_checks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

air_hloc_sanitizer_configure() {
  mkdir -p "$AIR_HLOC_SANITIZE_DIR"
  # shellcheck disable=SC2046
  CC=clang-14 CXX=clang++-14 cmake -S "$AIR_HLOC_ROOT" -B "$AIR_HLOC_SANITIZE_DIR" \
    -DAIR_HLOC_WITH_ROS=OFF -DAIR_HLOC_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" $(air_hloc_launcher_args) \
    >"$AIR_HLOC_SANITIZE_DIR/configure.log" 2>&1 ||
    { cat "$AIR_HLOC_SANITIZE_DIR/configure.log"; return 1; }
}

air_hloc_sanitizer_build() {  # targets to build
  air_hloc_sanitizer_configure || return 1
  cmake --build "$AIR_HLOC_SANITIZE_DIR" -j"$AIR_HLOC_JOBS" --target "$@"
}

# Every gtest the plain (catkin-free) build registers with CTest: the core's and the
# command-line tools', so that a new gtest is sanitized without editing a list.
air_hloc_sanitizer_gtests() {
  air_hloc_sanitizer_configure >/dev/null || return 1
  (cd "$AIR_HLOC_SANITIZE_DIR" && ctest -N) | sed -n 's/^ *Test *#[0-9]*: *\([A-Za-z0-9_]*\)$/\1/p'
}
