# Sourced by the scripts: paths and a PATH that catkin can configure with.
AIR_HLOC_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The catkin workspace lives inside the (git-ignored) build folder, its src/ linking back.
AIR_HLOC_WS="${AIR_HLOC_WS:-$AIR_HLOC_ROOT/build/ws}"
# ament/catkin helpers run the first python3 on PATH; a pyenv python3 lacks their modules.
export PATH="/usr/bin:$PATH"
export ROS_HOME="${ROS_HOME:-$AIR_HLOC_WS/ros_home}"
export ROS_LOG_DIR="${ROS_LOG_DIR:-$ROS_HOME/log}"
AIR_HLOC_JOBS="${AIR_HLOC_JOBS:-$(nproc)}"

air_hloc_build() {  # extra args go to catkin_make
  mkdir -p "$AIR_HLOC_WS/src"
  ln -sfn "$AIR_HLOC_ROOT" "$AIR_HLOC_WS/src/air_hloc"
  (cd "$AIR_HLOC_WS" && catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 \
      -DCMAKE_BUILD_TYPE=Release -j"$AIR_HLOC_JOBS" "$@")
}

air_hloc_source() {
  set +u
  # shellcheck disable=SC1091
  source "$AIR_HLOC_WS/devel/setup.bash"
  set -u
}
