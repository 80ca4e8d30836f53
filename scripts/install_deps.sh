#!/usr/bin/env bash
# Installs air_hloc's Debian 12 dependencies (ROS 1 from Debian's own packages).
set -euo pipefail
PACKAGES=(
  build-essential cmake git
  ros-base-dev catkin ros-message-generation
  libtf2-ros-dev libtf2-msgs-dev libcv-bridge-dev
  libimage-transport-dev libmessage-filters-dev libdiagnostic-updater-dev libsensor-msgs-dev
  libgeometry-msgs-dev libdiagnostic-msgs-dev libstd-srvs-dev librosbag-dev librostest-dev
  libvisualization-msgs-dev libnodelet-dev libnodeletlib-dev libnodeletlib-tools pluginlib-dev
  python3-rosbag python3-rosgraph python3-roslaunch python3-rostest python3-rospy python3-tf2-ros
  python3-sensor-msgs python3-geometry-msgs python3-tf2-msgs python3-std-srvs python3-diagnostic-msgs
  libopencv-dev libceres-dev libeigen3-dev libopenblas-dev libcli11-dev zlib1g-dev libhdf5-dev libssl-dev
  libgtest-dev libbenchmark-dev libboost-dev
  crossbuild-essential-arm64 qemu-user-static  # scripts/check_aarch64.sh (CI runs --smoke)
  clang-14 libclang-rt-14-dev python3-gencpp libroscpp-core-dev libxmlrpcpp-dev
  python3-numpy python3-matplotlib python3-onnx
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} Debian packages present"
  exit 0
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install_deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
