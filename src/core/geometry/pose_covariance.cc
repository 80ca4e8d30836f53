#include "air_hloc/geometry/pose_covariance.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>

namespace air_hloc {
namespace {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

}  // namespace

Matrix6d MoveCovariance(const Matrix6d& covariance, const Eigen::Vector3d& lever_arm) {
  // p' = p + dp + dtheta x l = p + dp - [l]x dtheta.
  Matrix6d jacobian = Matrix6d::Identity();
  jacobian.block<3, 3>(3, 0) = -Skew(lever_arm);
  return jacobian * covariance * jacobian.transpose();
}

Matrix6d ComposeCovariance(const Rigid3d& a_from_b, const Matrix6d& covariance_a_from_b,
                           const Rigid3d& b_from_c) {
  return MoveCovariance(covariance_a_from_b, a_from_b.rotation * b_from_c.translation);
}

bool IsUsableCovariance(const Matrix6d& covariance) {
  if (!covariance.allFinite()) return false;
  const double scale = covariance.cwiseAbs().maxCoeff();
  if (!(scale > 0)) return false;
  if (!covariance.isApprox(covariance.transpose(), 1e-9)) return false;
  const Eigen::LLT<Matrix6d> llt(covariance);
  if (llt.info() != Eigen::Success) return false;
  // A factorisation can succeed on a matrix that is singular to rounding.
  return llt.matrixLLT().diagonal().minCoeff() > 1e-12 * std::sqrt(scale);
}

Matrix6d UnknownCovariance() {
  Matrix6d c = Matrix6d::Zero();
  c.diagonal() << kUnknownRotationSigma * kUnknownRotationSigma,
      kUnknownRotationSigma * kUnknownRotationSigma, kUnknownRotationSigma * kUnknownRotationSigma,
      kUnknownPositionSigma * kUnknownPositionSigma, kUnknownPositionSigma * kUnknownPositionSigma,
      kUnknownPositionSigma * kUnknownPositionSigma;
  return c;
}

Matrix6d PublishedCovariance(const Matrix6d& covariance) {
  return IsUsableCovariance(covariance) ? covariance : UnknownCovariance();
}

Eigen::Matrix<double, 6, 1> PoseDifference(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::AngleAxisd delta(a.rotation * b.rotation.inverse());
  Eigen::Matrix<double, 6, 1> d;
  d.head<3>() = delta.angle() * delta.axis();
  d.tail<3>() = a.translation - b.translation;
  return d;
}

double PoseMahalanobis2(const Rigid3d& a, const Rigid3d& b, const Matrix6d& covariance) {
  if (!IsUsableCovariance(covariance)) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<double, 6, 1> d = PoseDifference(a, b);
  return d.dot(covariance.ldlt().solve(d));
}

}  // namespace air_hloc
