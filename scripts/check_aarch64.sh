#!/usr/bin/env bash
# aarch64 (Jetson Orin class) build and tests without a board: builds a sysroot from Debian
# 12's arm64 packages (downloaded and unpacked, never installed next to the amd64 ones),
# cross-compiles the core library, the CLI tools and the gtests (no ROS) with
# crossbuild-essential-arm64 and cmake/aarch64-linux-gnu.cmake, and runs under
# qemu-aarch64-static: the gtests; the demo's build/localise/evaluate steps on the scene an
# x86 build generated, whose poses must agree with the x86 build's; and the generator,
# whose ground truth must be byte-identical to x86's.
#
# Usage: scripts/check_aarch64.sh [--smoke]
#   --smoke   CI's short part: the architecture-specific kernels only (float16 codec with
#             NEON, matcher scan, OpenBLAS GEMM) and their gtests, compiled directly against
#             a small sysroot (build/aarch64-sysroot-smoke) and run under emulation.
# Environment:
#   AIR_HLOC_AARCH64_TOL_M, AIR_HLOC_AARCH64_TOL_DEG  pose agreement (default 0.01 m, 0.1 deg)
#   AIR_HLOC_SKIP_INSTALL=1                            skip the apt-get steps
#   AIR_HLOC_X86_BIN=DIR   x86 tools to compare with (default: a plain CMake build here)
#   AIR_HLOC_AARCH64_SCENE_ARGS                        air_hloc_generate_scene options
#   AIR_HLOC_AARCH64_GTESTS="a_test b_test"  only these gtests ("none": the demo alone)
#   AIR_HLOC_AARCH64_PARALLEL=N  run N gtests at once (default 1)
#   AIR_HLOC_AARCH64_DEMO=0   skip the x86 reference build, the demo and the generator
#                             comparison (for runs that only add gtests)
# Works on a fresh Debian 12 machine (root or sudo); everything it makes stays in build/.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
SYSROOT="$ROOT/build/aarch64-sysroot"
DEBS="$ROOT/build/aarch64-debs"
XBUILD="$ROOT/build/aarch64"
X86BUILD="$ROOT/build/x86-check"
JOBS="${AIR_HLOC_JOBS:-$(nproc)}"
TOL_M="${AIR_HLOC_AARCH64_TOL_M:-0.01}"
TOL_DEG="${AIR_HLOC_AARCH64_TOL_DEG:-0.1}"
PARALLEL="${AIR_HLOC_AARCH64_PARALLEL:-1}"
# The demo's scene, smaller than scripts/demo.sh's: emulation runs SIFT about 10x slower.
SCENE_ARGS="${AIR_HLOC_AARCH64_SCENE_ARGS:---width 320 --height 240 --focal 262.5 \
--db-sequences 2 --db-frames-per-seq 16 --query-sequences 1 --query-frames-per-seq 10}"
SMOKE=0
if [ "${1:-}" = --smoke ]; then
  SMOKE=1
  SYSROOT="$ROOT/build/aarch64-sysroot-smoke"
  DEBS="$ROOT/build/aarch64-debs-smoke"
fi
export PATH="/usr/bin:$PATH"  # Debian's python3 and cmake, as in scripts/env.sh
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
start=$(date +%s)
say() { echo "== check_aarch64 [$(($(date +%s) - start)) s]: $*"; }

# Shared libraries the binaries load: their whole dependency closure is unpacked.
RUNTIME_ROOTS=(libc6 libstdc++6 libgcc-s1 zlib1g libopencv-core406 libopencv-imgproc406
  libopencv-imgcodecs406 libopencv-features2d406 libopencv-calib3d406 libopencv-flann406
  libopencv-dnn406 libceres3 libgoogle-glog0v6 libgflags2.2 libopenblas0-pthread libhdf5-103-1 libssl3
  libboost-dev)  # headers only (Boost.Math), but a metapackage: its closure holds them
# Headers, link-time files and CMake configs: these packages only, not their dependencies
# (an arm64 libopencv-dev would otherwise pull in Qt, GTK and the codecs of every module).
BUILD_ONLY=(libc6-dev linux-libc-dev libcrypt-dev zlib1g-dev libeigen3-dev libcli11-dev
  libgtest-dev libopenblas-dev libopenblas-pthread-dev libceres-dev libgoogle-glog-dev
  libgflags-dev libsuitesparse-dev libopencv-dev libopencv-core-dev libopencv-imgproc-dev
  libopencv-imgcodecs-dev libopencv-features2d-dev libopencv-calib3d-dev libopencv-flann-dev
  libopencv-dnn-dev libhdf5-dev libssl-dev libcurl4-openssl-dev libaec-dev)
if [ "$SMOKE" = 1 ]; then
  RUNTIME_ROOTS=(libc6 libstdc++6 libgcc-s1 libopenblas0-pthread)
  BUILD_ONLY=(libc6-dev linux-libc-dev libcrypt-dev libeigen3-dev libgtest-dev libopenblas-dev
    libopenblas-pthread-dev libopencv-core-dev)
fi

install_tools() {
  [ "${AIR_HLOC_SKIP_INSTALL:-0}" = 1 ] && return
  local need=(crossbuild-essential-arm64 qemu-user-static cmake python3)
  local missing=() p
  for p in "${need[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
      missing+=("$p")
  done
  local update=0
  if ! dpkg --print-foreign-architectures | grep -qx arm64; then
    $SUDO dpkg --add-architecture arm64
    update=1
  fi
  # Index present for arm64? (a fresh machine after add-architecture has none yet)
  apt-cache show libc6:arm64 >/dev/null 2>&1 || update=1
  if [ $update = 1 ] || [ ${#missing[@]} -gt 0 ]; then $SUDO apt-get update -qq; fi
  if [ ${#missing[@]} -gt 0 ]; then
    say "installing ${missing[*]}"
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
      "${missing[@]}"
  fi
}

# Packages to unpack, one per line, "name:arm64" or, for architecture-independent ones
# (headers such as Eigen's), "name": the closure of the runtime roots over Depends and
# Pre-Depends (every alternative: apt-cache cannot tell which one is wanted), library
# packages only (no programs such as dpkg or tar), plus the build-only packages and every OpenCV module's runtime library
# (OpenCV's CMake config checks that each module's file exists, linked or not).
resolve_packages() {
  {
    apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks \
      --no-replaces --no-enhances "${RUNTIME_ROOTS[@]/%/:arm64}" |
      grep -E '^(lib[^ <]*|zlib1g):arm64$'  # zlib1g: the one library not named lib*
    [ "$SMOKE" = 1 ] || apt-cache depends --recurse --no-recommends --no-suggests \
      --no-conflicts --no-breaks --no-replaces --no-enhances libopencv-dev:arm64 |
      grep -E '^libopencv-[a-z0-9-]*406:arm64$'
    # One query for all (apt-cache loads its whole cache per call): the host's stanza says
    # whether a package is "Architecture: all".
    apt-cache show --no-all-versions "${BUILD_ONLY[@]}" |
      awk '/^Package:/ {p = $2} /^Architecture:/ {print ($2 == "all") ? p : p ":arm64"}'
  } | sort -u
}

# Debian's alternatives (libblas.so.3 and friends) are links that postinst scripts make;
# nothing runs them here, so point each at the OpenBLAS build, as on a robot with OpenBLAS.
link_alternatives() {
  local lib="$SYSROOT/usr/lib/aarch64-linux-gnu" name
  for name in libblas.so.3 liblapack.so.3 libblas.so liblapack.so libopenblas.so.0 \
      libopenblas.so; do
    if [ -e "$lib/openblas-pthread/$name" ]; then
      ln -sfn "openblas-pthread/$name" "$lib/$name"
    fi
  done
}

# Absolute links inside the packages (/usr/lib/...) would point at the host's amd64 files.
fix_absolute_links() {
  local link target
  while IFS= read -r -d '' link; do
    target="$(readlink "$link")"
    case "$target" in
      /*) ln -sfn "$(realpath -m --relative-to="$(dirname "$link")" "$SYSROOT$target")" "$link" ;;
    esac
  done < <(find "$SYSROOT" -type l -print0)
}

make_sysroot() {
  local list stamp="$SYSROOT/.packages"
  list="$(resolve_packages)"
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$list" ]; then
    say "sysroot up to date ($(wc -l <<<"$list") packages)"
    return
  fi
  # Only packages added since the last run, unless some were dropped: then from scratch.
  local todo="$list"
  if [ -f "$stamp" ] && [ -z "$(comm -23 "$stamp" <(echo "$list"))" ]; then
    todo="$(comm -13 "$stamp" <(echo "$list"))"
  else
    rm -rf "$SYSROOT"
  fi
  say "downloading $(wc -l <<<"$todo") arm64 packages"
  mkdir -p "$DEBS" "$SYSROOT"
  # shellcheck disable=SC2046
  (cd "$DEBS" && apt-get download -q $todo 2>&1 |
    grep -v "^W: Download is performed unsandboxed" || true)
  local pkg deb
  for pkg in $todo; do
    pkg="${pkg%:arm64}"
    deb=$(find "$DEBS" -maxdepth 1 \( -name "${pkg}_*_arm64.deb" -o -name "${pkg}_*_all.deb" \) |
      head -1)
    [ -n "$deb" ] || { echo "check_aarch64: download of $pkg failed" >&2; exit 1; }
    dpkg-deb -x "$deb" "$SYSROOT"
  done
  # Debian 12 is merged-/usr: /lib is /usr/lib (the dynamic loader lives there).
  for d in lib bin sbin; do
    if [ -d "$SYSROOT/$d" ] && [ ! -L "$SYSROOT/$d" ]; then
      cp -a "$SYSROOT/$d/." "$SYSROOT/usr/$d/" && rm -rf "${SYSROOT:?}/$d"
    fi
    ln -sfn "usr/$d" "$SYSROOT/$d"
  done
  fix_absolute_links
  link_alternatives
  echo "$list" >"$stamp"
  say "sysroot ready: $(du -sh "$SYSROOT" | cut -f1)"
}

cross_build() {
  local targets=("$@")
  cmake -S "$ROOT" -B "$XBUILD" -DCMAKE_TOOLCHAIN_FILE="$ROOT/cmake/aarch64-linux-gnu.cmake" \
    -DAIR_HLOC_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release >"$XBUILD.cmake.log" 2>&1 ||
    { cat "$XBUILD.cmake.log"; exit 1; }
  cmake --build "$XBUILD" -j"$JOBS" --target "${targets[@]}"
  aarch64-linux-gnu-readelf -h "$XBUILD/${targets[0]}" 2>/dev/null | grep -q AArch64 ||
    aarch64-linux-gnu-readelf -h "$XBUILD/bin/${targets[0]}" | grep -q AArch64
}

# The smoke test binary: the kernels and their tests, straight through the cross compiler
# with the flags of a CMake Release build (no CMake configure: that needs the whole sysroot).
smoke_build() {
  local inc="$SYSROOT/usr/include"
  mkdir -p "$XBUILD-smoke"
  aarch64-linux-gnu-g++ --sysroot="$SYSROOT" -std=gnu++17 -O3 -DNDEBUG -Wall -Wextra \
    -Wno-unused-parameter -Wno-psabi -I"$ROOT/include" -I"$inc/eigen3" -I"$inc/opencv4" \
    -I"$inc/aarch64-linux-gnu/openblas-pthread" \
    "$ROOT/src/core/map/descriptor_codec.cc" "$ROOT/src/core/features/matcher.cc" \
    "$ROOT/test/descriptor_codec_test.cc" "$ROOT/test/matcher_test.cc" \
    -o "$XBUILD-smoke/kernels_test" -lgtest_main -lgtest -lopenblas -pthread
  aarch64-linux-gnu-readelf -h "$XBUILD-smoke/kernels_test" | grep -q AArch64
}

# One gtest under emulation, its log and JUnit XML in $1 (the build folder).
run_gtest() {
  local dir="$1" t="$2"
  if ! (cd "$dir" && qemu-aarch64-static -L "$SYSROOT" "./$t" \
      --gtest_output="xml:$dir/test_results/aarch64_$t.xml" >"$dir/$t.log" 2>&1); then
    tail -30 "$dir/$t.log"
    return 1
  fi
  tail -1 "$dir/$t.log"
}

# $PARALLEL gtests at a time (each is single-threaded under qemu; emulation is what costs).
run_gtests() {
  local failed=0 t running=0
  mkdir -p "$1/test_results"
  local dir="$1"
  shift
  for t in "$@"; do
    say "gtest $t (emulated)"
    run_gtest "$dir" "$t" &
    running=$((running + 1))
    if [ "$running" -ge "$PARALLEL" ]; then
      wait -n || failed=1
      running=$((running - 1))
    fi
  done
  while [ "$running" -gt 0 ]; do
    wait -n || failed=1
    running=$((running - 1))
  done
  return $failed
}

# The demo's steps on the scene in $3 (generated there first when $4 is "generate"), with
# $1 holding the tools and the rest a launcher prefix.
demo_steps() {
  local bin="$1" out="$2" scene="$3" generate="$4" run=("${@:5}")
  rm -rf "$out" && mkdir -p "$out"
  if [ "$generate" = generate ]; then
    # shellcheck disable=SC2086
    "${run[@]}" "$bin/air_hloc_generate_scene" --out "$scene" --seed 1 $SCENE_ARGS \
      >"$out/generate.txt"
  fi
  "${run[@]}" "$bin/air_hloc_build_map" --dataset "$scene" --out "$out/demo.map" \
    --quiet >"$out/build.txt"
  for mode in fixed air; do
    "${run[@]}" "$bin/air_hloc_localise" --map "$out/demo.map" --dataset "$scene" \
      --mode "$mode" --k 10 --threads 1 --out "$out/results_$mode.txt" --quiet \
      >"$out/localise_$mode.txt"
    "${run[@]}" "$bin/air_hloc_evaluate" --results "$out/results_$mode.txt" \
      --dataset "$scene" >"$out/evaluate_$mode.txt"
  done
}

# The generator under emulation against x86's: the same poses and calibration (byte for
# byte), and how many rendered images differ (JPEG encoding is not bit-exact across
# architectures, so the demo itself runs both builds on x86's images).
compare_scenes() {
  local a="$1" b="$2" f differ=0 images=0 geometry=0
  while IFS= read -r f; do
    case "$f" in
      *.color.jpg | *.color.png)
        images=$((images + 1))
        cmp -s "$a/$f" "$b/$f" || differ=$((differ + 1))
        ;;
      *) cmp -s "$a/$f" "$b/$f" || { echo "  generator: $f differs"; geometry=1; } ;;
    esac
  done < <(cd "$a" && find . -type f | sort)
  echo "  generator: $differ of $images images differ in some bytes; poses and calibration" \
    "$([ $geometry = 0 ] && echo identical || echo DIFFER)"
  return $geometry
}

TOOLS=(air_hloc_generate_scene air_hloc_build_map air_hloc_localise air_hloc_evaluate
  air_hloc_sweep air_hloc_calibrate air_hloc_map_load_bench)

compare_demo() {
  # The x86 reference: $AIR_HLOC_X86_BIN (tools of an x86 build of the same code, e.g. the
  # catkin devel folder), else a plain CMake build here.
  X86BIN="${AIR_HLOC_X86_BIN:-}"
  if [ -z "$X86BIN" ]; then
    say "x86 reference build (no ROS)"
    launcher=()
    command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
    export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$(dirname "$ROOT")}"  # hits across build folders
    cmake -S "$ROOT" -B "$X86BUILD" -DAIR_HLOC_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release \
      "${launcher[@]}" >"$X86BUILD.cmake.log" 2>&1 || { cat "$X86BUILD.cmake.log"; exit 1; }
    cmake --build "$X86BUILD" -j"$JOBS" --target air_hloc_generate_scene air_hloc_build_map \
      air_hloc_localise air_hloc_evaluate
    X86BIN="$X86BUILD/bin"
  fi

  # The demo first (the poses are the main check), then the gtests.
  DEMO="$ROOT/build/aarch64-demo"
  say "demo on x86 ($X86BIN)"
  # Its own libair_hloc_core.so first, whatever the tools' run path says.
  demo_steps "$X86BIN" "$DEMO/x86" "$DEMO/x86/scene" generate \
    env LD_LIBRARY_PATH="$X86BIN:$X86BIN/../lib"
  say "demo on aarch64 (emulated), on x86's scene"
  demo_steps "$XBUILD/bin" "$DEMO/aarch64" "$DEMO/x86/scene" reuse \
    qemu-aarch64-static -L "$SYSROOT"
  for mode in fixed air; do
    /usr/bin/python3 "$ROOT/scripts/compare_poses.py" --tol-m "$TOL_M" --tol-deg "$TOL_DEG" \
      "$DEMO/x86/results_$mode.txt" "$DEMO/aarch64/results_$mode.txt" || compare_rc=1
    for arch in x86 aarch64; do
      echo "  $mode $arch: $(grep -m1 '^all ' "$DEMO/$arch/evaluate_$mode.txt" || true)"
    done
  done
  say "the generator under emulation"
  rm -rf "$DEMO/aarch64-scene"
  # shellcheck disable=SC2086
  qemu-aarch64-static -L "$SYSROOT" "$XBUILD/bin/air_hloc_generate_scene" \
    --out "$DEMO/aarch64-scene" --seed 1 $SCENE_ARGS >/dev/null
  compare_scenes "$DEMO/x86/scene" "$DEMO/aarch64-scene" || compare_rc=1
  say "poses $([ $compare_rc = 0 ] && echo agree || echo DIFFER)"
}

install_tools
make_sysroot
if [ "$SMOKE" = 1 ]; then
  say "cross-building the kernels' gtests"
  smoke_build
  run_gtests "$XBUILD-smoke" kernels_test
  say "smoke passed"
  exit 0
fi

say "cross-building the core and ${#TOOLS[@]} tools"
cross_build "${TOOLS[@]}"
# Every gtest of the plain (catkin-free) build, as its CTest registry lists them (the ROS
# ones are not registered there).
mapfile -t GTESTS < <(cd "$XBUILD" && ctest -N | sed -n 's/^ *Test *#[0-9]*: *\([A-Za-z0-9_]*\)$/\1/p')
if [ -n "${AIR_HLOC_AARCH64_GTESTS:-}" ]; then
  read -r -a GTESTS <<<"${AIR_HLOC_AARCH64_GTESTS/none/}"
fi

compare_rc=0
poses="not compared"
if [ "${AIR_HLOC_AARCH64_DEMO:-1}" != 0 ]; then
  compare_demo
  poses="$([ $compare_rc = 0 ] && echo agree || echo DIFFER)"
fi

gtest_rc=0
if [ ${#GTESTS[@]} -gt 0 ]; then
  say "cross-building ${#GTESTS[@]} gtests"
  cross_build "${GTESTS[@]}"
  run_gtests "$XBUILD" "${GTESTS[@]}" || gtest_rc=1
fi
say "done: gtests $([ ${#GTESTS[@]} = 0 ] && echo "not run" || { [ $gtest_rc = 0 ] && echo passed || echo FAILED; })," \
  "poses $poses"
[ $gtest_rc = 0 ] && [ $compare_rc = 0 ]
