#!/usr/bin/env bash
# Builds and tests the optional ONNX Runtime engine on Debian 12, which packages no
# onnxruntime (docs/onnx.md). It assembles build/onnxruntime-prefix from
# - the headers of Debian 13's libonnxruntime-dev (1.21), fetched with a private apt
#   configuration (the system's apt sources and state are only read, never changed; the
#   Debian mirror is the one the system's own sources name);
# - libonnxruntime.so.1 from npm's onnxruntime-node (about 115 MB; it needs glibc 2.28,
#   while Debian 13's own library needs 2.38). ORT's C API is versioned, so the older
#   headers work with the newer library;
# then configures a plain (catkin-free) CMake build in build/ort against it, builds the
# engine's tests and air_hloc_check_model, runs them and the operator table
# (scripts/onnx_op_support.sh), and prints a summary. Not part of .ci/run (it downloads).
#
#   scripts/check_onnxruntime.sh [--deb FILE.deb] [--npm-tgz FILE.tgz]
#     --deb, --npm-tgz: use files fetched before instead of downloading them.
set -euo pipefail
source "$(dirname "$0")/env.sh"
ROOT="$AIR_HLOC_ROOT"
NPM_VERSION=1.31.1
DL="$ROOT/build/onnxruntime-download"
PREFIX="$ROOT/build/onnxruntime-prefix"
BUILD="$ROOT/build/ort"
DEB="" TGZ=""
while [ $# -gt 0 ]; do
  case "$1" in
    --deb) DEB="$(realpath "$2")"; shift 2 ;;
    --npm-tgz) TGZ="$(realpath "$2")"; shift 2 ;;
    *) echo "usage: $0 [--deb FILE.deb] [--npm-tgz FILE.tgz]" >&2; exit 2 ;;
  esac
done
START=$(date +%s)
mkdir -p "$DL"

# The first Debian archive URI among the system's own apt sources (deb822 .sources files
# or one-line lists) whose suite is this release's own (not -security).
debian_uri() {
  /usr/bin/python3 - <<'EOF'
import glob, re
codename = re.search(r"^VERSION_CODENAME=(\S+)", open("/etc/os-release").read(), re.M).group(1)
for path in sorted(glob.glob("/etc/apt/sources.list.d/*.sources")):
    for para in open(path).read().split("\n\n"):
        f = dict(re.findall(r"^(\w[\w-]*):\s*(.*)$", para, re.M))
        if "deb" in f.get("Types", "").split() and codename in f.get("Suites", "").split():
            print(f["URIs"].split()[0]); raise SystemExit
for path in ["/etc/apt/sources.list"] + sorted(glob.glob("/etc/apt/sources.list.d/*.list")):
    try:
        lines = open(path).read().splitlines()
    except OSError:
        continue
    for line in lines:
        words = re.sub(r"\[[^]]*\]", "", line.split("#")[0]).split()
        if len(words) >= 3 and words[0] == "deb" and words[2] == codename:
            print(words[1]); raise SystemExit
raise SystemExit("no deb source for " + codename + " in /etc/apt")
EOF
}

fetch_deb() {
  local uri apt_dir="$DL/apt"
  uri="$(debian_uri)"
  mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial"
  echo "deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $uri trixie main" \
    >"$apt_dir/sources.list"
  local apt=(apt-get -q -o "Dir::Etc::SourceList=$apt_dir/sources.list"
    -o Dir::Etc::SourceParts=/dev/null -o "Dir::State::Lists=$apt_dir/lists"
    -o "Dir::Cache=$apt_dir/cache")
  "${apt[@]}" update >"$DL/apt-update.log" 2>&1
  (cd "$DL" && "${apt[@]}" download libonnxruntime-dev >"$DL/apt-download.log" 2>&1)
  DEB="$(ls "$DL"/libonnxruntime-dev_*.deb | head -1)"
}

assemble_prefix() {
  local arch npm_arch lib
  arch="$(dpkg --print-architecture)"
  case "$arch" in amd64) npm_arch=x64 ;; arm64) npm_arch=arm64 ;;
    *) echo "onnxruntime-node has no linux/$arch library" >&2; exit 1 ;; esac
  [ -n "$DEB" ] || fetch_deb
  if [ -z "$TGZ" ]; then
    TGZ="$DL/onnxruntime-node-$NPM_VERSION.tgz"
    [ -f "$TGZ" ] || (cd "$DL" && npm pack --silent "onnxruntime-node@$NPM_VERSION" >/dev/null)
  fi
  rm -rf "$PREFIX" "$DL/deb" "$DL/package"
  mkdir -p "$PREFIX/include" "$PREFIX/lib"
  dpkg-deb -x "$DEB" "$DL/deb"
  cp -r "$DL/deb/usr/include/onnxruntime" "$PREFIX/include/"
  lib="package/bin/napi-v6/linux/$npm_arch/libonnxruntime.so.1"
  tar -xzf "$TGZ" -C "$DL" "$lib"
  cp "$DL/$lib" "$PREFIX/lib/libonnxruntime.so.$NPM_VERSION"
  ln -s "libonnxruntime.so.$NPM_VERSION" "$PREFIX/lib/libonnxruntime.so.1"
  ln -s libonnxruntime.so.1 "$PREFIX/lib/libonnxruntime.so"
  HEADERS="$(basename "$DEB")"
  GLIBC="$(objdump -T "$PREFIX/lib/libonnxruntime.so.1" | grep -o 'GLIBC_[0-9.]*' | sort -uV |
    tail -1)"
}

build_and_test() {
  # shellcheck disable=SC2046
  cmake -S "$ROOT" -B "$BUILD" -DAIR_HLOC_WITH_ROS=OFF -DCMAKE_BUILD_TYPE=Release \
    -DAIR_HLOC_ONNXRUNTIME_ROOT="$PREFIX" $(air_hloc_launcher_args) >"$DL/configure.log"
  grep "ONNX Runtime engine" "$DL/configure.log"
  cmake --build "$BUILD" -j"$AIR_HLOC_JOBS" --target onnx_engine_test onnx_test onnx_sparse_test \
    air_hloc_check_model air_hloc_op_models >"$DL/build.log"
  BUILT=$(date +%s)
  local t
  for t in onnx_engine_test onnx_test onnx_sparse_test; do
    if (cd "$BUILD" && "./$t" --gtest_brief=1 >"$DL/$t.log" 2>&1); then
      RESULTS+=("$t: $(grep -E '^\[  (PASSED|SKIPPED) +\] [0-9]+ test' "$DL/$t.log" | tr -s ' []' ' ' | paste -sd,)")
    else
      RESULTS+=("$t: FAILED (see $DL/$t.log)")
      FAILED=1
    fi
  done
}

RESULTS=() FAILED=0
assemble_prefix
build_and_test
rm -rf "$DL/op_support"
"$ROOT/scripts/onnx_op_support.sh" "$BUILD/bin/air_hloc_check_model" "$DL/op_support" \
  >"$DL/op_support.md"
echo "== check_onnxruntime summary"
echo "headers:  $HEADERS"
echo "library:  onnxruntime-node $NPM_VERSION libonnxruntime.so.1 (needs $GLIBC; this system: $(ldd --version | head -1 | grep -o '[0-9.]*$'))"
echo "engines:  $("$BUILD/bin/air_hloc_check_model" "$BUILD/test_onnx/dense.onnx" |
  grep '^engine' | cut -d' ' -f2-3 | paste -sd,)"
printf '%s\n' "${RESULTS[@]}"
echo "operator table ($DL/op_support.md):"
cat "$DL/op_support.md"
echo "time: $(($(date +%s) - START)) s in all, of which tests and table $(($(date +%s) - BUILT)) s"
exit "$FAILED"
