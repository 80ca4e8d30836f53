// Rigid transforms named a_from_b: a point in frame b maps to frame a by
// a_from_b * p_b. Mirrors COLMAP's Rigid3d so that cam_from_world reads as it does there.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace air_hloc {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  // From a 4x4 (or 3x4) homogeneous matrix.
  static Rigid3d FromMatrix(const Eigen::Matrix4d& m);
  Eigen::Matrix4d ToMatrix() const;
  Eigen::Matrix<double, 3, 4> ToMatrix3x4() const;

  Rigid3d Inverse() const;
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Rigid3d operator*(const Rigid3d& b_from_c) const {
    return Rigid3d(rotation * b_from_c.rotation, rotation * b_from_c.translation + translation);
  }
};

// Camera centre in world coordinates for a cam_from_world transform.
inline Eigen::Vector3d ProjectionCenter(const Rigid3d& cam_from_world) {
  return -(cam_from_world.rotation.inverse() * cam_from_world.translation);
}

// The optical axis (the camera's +z) in world coordinates.
inline Eigen::Vector3d OpticalAxis(const Rigid3d& cam_from_world) {
  return cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
}

// Two cameras within max_distance_m of each other whose optical axes lie within
// max_angle_deg: about the same viewpoint.
inline bool SharesViewpoint(const Rigid3d& a_from_world, const Rigid3d& b_from_world,
                            double max_distance_m, double max_angle_deg) {
  return (ProjectionCenter(a_from_world) - ProjectionCenter(b_from_world)).norm() <=
             max_distance_m &&
         OpticalAxis(a_from_world).dot(OpticalAxis(b_from_world)) >=
             std::cos(max_angle_deg * M_PI / 180.0);
}

// Position error (m) between camera centres and rotation error (deg), as in the paper:
// ATE = |c_gt - c_est|, ARE = 2 acos |<q_gt^-1 q_est>_w|.
double PositionErrorMeters(const Rigid3d& cam_from_world_gt, const Rigid3d& cam_from_world_est);
double RotationErrorDegrees(const Rigid3d& cam_from_world_gt, const Rigid3d& cam_from_world_est);

}  // namespace air_hloc
