#include "air_hloc/pose/absolute_pose.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "air_hloc/pose/p3p.h"

namespace air_hloc {
namespace {

// Points whose spread across the main direction is below this fraction of the spread along
// it (in variance) are treated as collinear: the pose then has a free rotation about the line.
constexpr double kCollinearVarianceRatio = 1e-10;

bool AllCollinear(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : points) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(cov, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = eig.eigenvalues();  // ascending
  return !(ev[2] > 0) || ev[1] <= kCollinearVarianceRatio * ev[2];
}

}  // namespace

AbsolutePoseEstimator::AbsolutePoseEstimator(const std::vector<Eigen::Vector2d>& normalized,
                                             const std::vector<Eigen::Vector3d>& points3d,
                                             double focal)
    : normalized_(normalized), points3d_(points3d), focal2_(focal * focal) {
  bearings_.reserve(normalized.size());
  for (const Eigen::Vector2d& x : normalized) bearings_.push_back(x.homogeneous().normalized());
}

void AbsolutePoseEstimator::MinimalSolve(const std::vector<int>& sample,
                                         std::vector<Rigid3d>* models) const {
  const Eigen::Vector3d bearings[3] = {bearings_[sample[0]], bearings_[sample[1]],
                                       bearings_[sample[2]]};
  const Eigen::Vector3d points[3] = {points3d_[sample[0]], points3d_[sample[1]],
                                     points3d_[sample[2]]};
  SolveP3P(bearings, points, models);
}

double AbsolutePoseEstimator::SquaredError(const Rigid3d& cam_from_world, int i) const {
  const Eigen::Vector3d p = cam_from_world * points3d_[i];
  // Behind (or at) the camera: never an inlier.
  if (!(p.z() > std::numeric_limits<double>::epsilon())) {
    return std::numeric_limits<double>::infinity();
  }
  const double inv_z = 1.0 / p.z();
  const double du = p.x() * inv_z - normalized_[i].x();
  const double dv = p.y() * inv_z - normalized_[i].y();
  return (du * du + dv * dv) * focal2_;
}

void AbsolutePoseEstimator::LocalOptimize(const std::vector<int>& inliers,
                                          Rigid3d* cam_from_world) const {
  using Matrix6d = Eigen::Matrix<double, 6, 6>;
  using Vector6d = Eigen::Matrix<double, 6, 1>;
  if (inliers.size() < 3) return;

  // Sum of squared normalised errors; points behind the camera count as a large error.
  auto cost = [&](const Rigid3d& pose) {
    double c = 0;
    for (int i : inliers) {
      const Eigen::Vector3d p = pose * points3d_[i];
      if (!(p.z() > 0)) {
        c += 1.0;
        continue;
      }
      c += (p.hnormalized() - normalized_[i]).squaredNorm();
    }
    return c;
  };

  Rigid3d pose = *cam_from_world;
  double current = cost(pose);
  // Left perturbation (R, t) <- Exp(w) (R, t) + (0, d): dp = -[p]x w + d.
  for (int it = 0; it < 5; ++it) {
    Matrix6d jtj = Matrix6d::Zero();
    Vector6d jtr = Vector6d::Zero();
    const Eigen::Matrix3d rot = pose.rotation.toRotationMatrix();
    for (int i : inliers) {
      const Eigen::Vector3d p = rot * points3d_[i] + pose.translation;
      if (!(p.z() > 0)) continue;
      const double inv_z = 1.0 / p.z();
      const double u = p.x() * inv_z, v = p.y() * inv_z;
      const double ru = u - normalized_[i].x(), rv = v - normalized_[i].y();
      Vector6d ju, jv;
      ju << -u * v, 1.0 + u * u, -v, inv_z, 0.0, -u * inv_z;
      jv << -(1.0 + v * v), u * v, u, 0.0, inv_z, -v * inv_z;
      jtj.noalias() += ju * ju.transpose() + jv * jv.transpose();
      jtr += ju * ru + jv * rv;
    }
    const Eigen::LDLT<Matrix6d> ldlt(jtj);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) break;
    const Vector6d delta = -ldlt.solve(jtr);
    if (!delta.allFinite()) break;
    const double angle = delta.head<3>().norm();
    const Eigen::Quaterniond dq =
        angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, delta.head<3>() / angle))
                  : Eigen::Quaterniond::Identity();
    Rigid3d next((dq * pose.rotation).normalized(), dq * pose.translation + delta.tail<3>());
    const double next_cost = cost(next);
    if (!(next_cost < current)) break;  // Gauss-Newton overshot: keep the better pose.
    const bool converged = current - next_cost < 1e-12 * current;
    pose = next;
    current = next_cost;
    if (converged) break;
  }
  *cam_from_world = pose;
}

bool EstimateAbsolutePose(const RansacOptions& options,
                          const std::vector<Eigen::Vector2d>& points2d,
                          const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                          Rigid3d* cam_from_world, std::vector<int>* inliers, RansacStats* stats) {
  if (cam_from_world == nullptr || inliers == nullptr) return false;
  inliers->clear();
  if (stats != nullptr) *stats = RansacStats();
  // P3P needs 3 points, but 3 always fit exactly: a 4th is needed to verify anything.
  if (points2d.size() != points3d.size() || points2d.size() < 4) return false;
  std::string why;
  if (!camera.IsValid(&why)) return false;
  // Keypoints that no ray reaches (outside a fisheye's image circle, beyond the fold of a
  // distortion polynomial) take no part; kept maps the rest back to the caller's indices.
  std::vector<Eigen::Vector2d> normalized;
  std::vector<Eigen::Vector3d> kept_points3d;
  std::vector<int> kept;
  normalized.reserve(points2d.size());
  for (size_t i = 0; i < points2d.size(); ++i) {
    if (!points2d[i].allFinite() || !points3d[i].allFinite()) return false;
  }
  // All at once: a fisheye's are undistorted by one OpenCV call (geometry/camera.h).
  const std::vector<Eigen::Vector2d> undistorted = camera.ImageToNormalized(points2d);
  for (size_t i = 0; i < points2d.size(); ++i) {
    const Eigen::Vector2d& n = undistorted[i];
    if (!n.allFinite()) continue;
    normalized.push_back(n);
    kept_points3d.push_back(points3d[i]);
    kept.push_back(static_cast<int>(i));
  }
  if (kept.size() < 4 || AllCollinear(kept_points3d)) return false;

  // Normalised errors times the mean focal length approximate pixel errors.
  const double focal = 0.5 * (camera.FocalX() + camera.FocalY());
  const AbsolutePoseEstimator estimator(normalized, kept_points3d, focal);
  Rigid3d model;
  const RansacStats result = LoRansac(options, estimator, &model, inliers);
  for (int& index : *inliers) index = kept[index];
  if (stats != nullptr) *stats = result;
  if (!inliers->empty()) *cam_from_world = model;
  return true;
}

std::vector<int> ExplainedCorrespondences(const Rigid3d& cam_from_world,
                                          const std::vector<Eigen::Vector2d>& points2d,
                                          const std::vector<Eigen::Vector3d>& points3d,
                                          const Camera& camera, double max_error) {
  std::vector<int> explained;
  const double max_error2 = max_error * max_error;
  for (size_t i = 0; i < points2d.size(); ++i) {
    const Eigen::Vector3d p = cam_from_world * points3d[i];
    if (!(p.z() > 0)) continue;
    if ((camera.NormalizedToImage(p.hnormalized()) - points2d[i]).squaredNorm() < max_error2)
      explained.push_back(static_cast<int>(i));
  }
  return explained;
}

}  // namespace air_hloc
