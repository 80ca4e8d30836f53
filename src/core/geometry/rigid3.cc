#include "air_hloc/geometry/rigid3.h"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

namespace air_hloc {

Rigid3d Rigid3d::FromMatrix(const Eigen::Matrix4d& m) {
  // Project onto SO(3) so that a slightly non-orthogonal input (e.g. parsed from text with
  // few digits) still gives a unit quaternion of the nearest rotation.
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  const Eigen::Matrix3d v = svd.matrixV();
  if ((u * v.transpose()).determinant() < 0) u.col(2) *= -1;
  const Eigen::Matrix3d rot = u * v.transpose();
  return Rigid3d(Eigen::Quaterniond(rot).normalized(), m.topRightCorner<3, 1>());
}

Eigen::Matrix4d Rigid3d::ToMatrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
  m.topRightCorner<3, 1>() = translation;
  return m;
}

Eigen::Matrix<double, 3, 4> Rigid3d::ToMatrix3x4() const {
  Eigen::Matrix<double, 3, 4> m;
  m.leftCols<3>() = rotation.toRotationMatrix();
  m.col(3) = translation;
  return m;
}

Rigid3d Rigid3d::Inverse() const {
  const Eigen::Quaterniond inv = rotation.conjugate();
  return Rigid3d(inv, -(inv * translation));
}

double PositionErrorMeters(const Rigid3d& cam_from_world_gt, const Rigid3d& cam_from_world_est) {
  return (ProjectionCenter(cam_from_world_gt) - ProjectionCenter(cam_from_world_est)).norm();
}

double RotationErrorDegrees(const Rigid3d& cam_from_world_gt, const Rigid3d& cam_from_world_est) {
  const Eigen::Quaterniond d = cam_from_world_gt.rotation.normalized().conjugate() *
                               cam_from_world_est.rotation.normalized();
  // 2 atan2(|v|, |w|) equals 2 acos|w| for unit quaternions but keeps full precision for
  // small angles, where acos near 1 loses about half the digits.
  const double angle = 2.0 * std::atan2(d.vec().norm(), std::abs(d.w()));
  return angle * 180.0 / M_PI;
}

}  // namespace air_hloc
