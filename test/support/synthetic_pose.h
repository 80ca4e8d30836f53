// Synthetic 2D-3D data for the pose tests (absolute_pose_test, refine_test).
#pragma once

#include <Eigen/Core>
#include <set>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {
namespace testing {

struct PoseScene {
  Rigid3d cam_from_world;
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::set<int> outliers;  // indices whose 2D point was replaced
};

// VGA with strong OpenCV distortion, so that tests exercise the distortion path.
inline Camera DistortedCamera() {
  Camera c;
  c.model = CameraModel::kOpenCV;
  c.width = 640;
  c.height = 480;
  c.params = {520, 515, 318, 242, -0.25, 0.08, 0.001, -0.001};
  return c;
}

// The world point that `camera` at world_from_cam sees at `pixel`, `depth` metres away.
inline Eigen::Vector3d PointSeenAt(const Camera& camera, const Rigid3d& world_from_cam,
                                   const Eigen::Vector2d& pixel, double depth) {
  return world_from_cam * (depth * camera.ImageToNormalized(pixel).homogeneous());
}

}  // namespace testing
}  // namespace air_hloc
