# Sourced by the scripts: paths and a PATH that catkin can configure with.
AIR_HLOC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The catkin workspace lives inside the (git-ignored) build folder, its src/ linking back.
AIR_HLOC_WS="${AIR_HLOC_WS:-$AIR_HLOC_ROOT/build/ws}"
# ament/catkin helpers run the first python3 on PATH; a pyenv python3 lacks their modules.
export PATH="/usr/bin:$PATH"
export ROS_HOME="${ROS_HOME:-$AIR_HLOC_WS/ros_home}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$ROS_HOME/log}"
AIR_HLOC_JOBS="${AIR_HLOC_JOBS:-$(nproc)}"

# The workspace's package folder holds one link per top-level entry of the repository, all
# but build/: a single link to the repository would let roslaunch, which searches a
# package's folder following links, find every launch file again through build/ws/src.
air_hloc_link_package() {
  local pkg="$AIR_HLOC_WS/src/air_hloc" entry
  if [ -L "$pkg" ]; then rm "$pkg"; fi  # the single link of earlier versions
  mkdir -p "$pkg"
  find "$pkg" -mindepth 1 -maxdepth 1 -type l -delete
  for entry in "$AIR_HLOC_ROOT"/* "$AIR_HLOC_ROOT"/.[!.]*; do
    [ -e "$entry" ] || continue
    case "$(basename "$entry")" in build | .git) continue ;; esac
    ln -s "$entry" "$pkg/$(basename "$entry")"
  done
}

# ccache, when installed, makes rebuilds in other clones or worktrees cheap; paths below
# CCACHE_BASEDIR are hashed relative to the build folder, so clones side by side share hits.
air_hloc_launcher_args() {
  if command -v ccache >/dev/null 2>&1 && [ "${AIR_HLOC_CCACHE:-1}" = 1 ]; then
    export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$(dirname "$AIR_HLOC_ROOT")}"
    echo "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
  fi
}

air_hloc_build() {  # extra args go to catkin_make
  mkdir -p "$AIR_HLOC_WS/src"
  air_hloc_link_package
  # shellcheck disable=SC2046
  (cd "$AIR_HLOC_WS" && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 \
      -DCMAKE_BUILD_TYPE=Release $(air_hloc_launcher_args) -j"$AIR_HLOC_JOBS" "$@")
}

air_hloc_source() {
  set +u
  # shellcheck disable=SC1091
  source "$AIR_HLOC_WS/devel/setup.bash"
  set -u
}

# The replay scripts' DATASET MAP OUT_DIR arguments as absolute paths in $DATASET, $MAP and
# $OUT (OUT_DIR created); a usage line and exit 2 otherwise.
air_hloc_replay_args() {
  if [ $# -ne 3 ]; then
    echo "usage: $0 DATASET MAP OUT_DIR" >&2
    exit 2
  fi
  DATASET="$(realpath "$1")"
  MAP="$(realpath "$2")"
  mkdir -p "$3"
  OUT="$(realpath "$3")"
}
# Starts a private roscore on a free port (so that a running ROS system is not disturbed),
# exports ROS_MASTER_URI and sets ROSCORE_PID; waits until the master answers. The caller
# stops it (kill -INT "$ROSCORE_PID").
air_hloc_start_roscore() {  # LOG_FILE
  local port
  port="$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])')"
  export ROS_MASTER_URI="http://localhost:$port"
  roscore -p "$port" >"$1" 2>&1 &
  ROSCORE_PID=$!
  local _
  for _ in $(seq 100); do air_hloc_master_up && return 0; sleep 0.2; done
  echo "roscore did not start (see $1)" >&2
  return 1
}
air_hloc_master_up() {
  /usr/bin/python3 -c 'import rosgraph, sys; sys.exit(0 if rosgraph.is_master_online() else 1)'
}
# Stops what a script started, as an EXIT trap: its roslaunch ($LAUNCH_PID), then its
# roscore ($ROSCORE_PID).
air_hloc_stop_ros() {
  [ -n "${LAUNCH_PID:-}" ] && kill -INT "$LAUNCH_PID" 2>/dev/null && wait "$LAUNCH_PID" 2>/dev/null
  [ -n "${ROSCORE_PID:-}" ] && kill -INT "$ROSCORE_PID" 2>/dev/null &&
    wait "$ROSCORE_PID" 2>/dev/null
  return 0
}
