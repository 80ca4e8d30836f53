#include "air_hloc/pose/refine.h"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <utility>

#include <ceres/ceres.h>

#include "air_hloc/geometry/camera_projection.h"

namespace air_hloc {
namespace {

// Pixel reprojection residual of one fixed world point, through the full camera model
// (distortion included) so that the refined pose matches what the camera observes.
struct PoseReprojectionCost {
  PoseReprojectionCost(const Camera& camera, const Eigen::Vector2d& pixel,
                       const Eigen::Vector3d& point)
      : model(camera.model), params(camera.params.data()), pixel(pixel), point(point) {}

  template <typename T>
  bool operator()(const T* const q_ptr, const T* const t_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_ptr);
    const Eigen::Matrix<T, 3, 1> p = q * point.cast<T>() + t;
    return ReprojectionResidual(model, params, p, pixel, residual);
  }

  CameraModel model;
  const double* params;
  Eigen::Vector2d pixel;
  Eigen::Vector3d point;
};

// d(world_from_cam as [dtheta_world, dc]) / d(Ceres tangent [delta_q, dt]). The manifold's
// Plus is q <- [cos|d|, sin|d| d/|d|] * q, a rotation by 2|d| about d in the camera frame.
// With R_wc = R_cw^T and c = -R_wc t, to first order:
//   dtheta_world = -2 R_wc delta_q,   dc = -2 R_wc [t]x delta_q - R_wc dt.
Matrix6d TangentToWorldFromCamJacobian(const Rigid3d& cam_from_world) {
  const Eigen::Matrix3d r_wc = cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d& t = cam_from_world.translation;
  Eigen::Matrix3d t_cross;
  t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Matrix6d jac = Matrix6d::Zero();
  jac.topLeftCorner<3, 3>() = -2.0 * r_wc;
  jac.bottomLeftCorner<3, 3>() = -2.0 * r_wc * t_cross;
  jac.bottomRightCorner<3, 3>() = -r_wc;
  return jac;
}

}  // namespace

void PoseRefinementOptions::Check() const {
  if (!(loss_scale > 0))
    throw std::invalid_argument("PoseRefinementOptions: loss_scale must be > 0");
  if (max_num_iterations < 1) {
    throw std::invalid_argument("PoseRefinementOptions: max_num_iterations must be >= 1");
  }
}

bool RefinePose(const PoseRefinementOptions& options, const std::vector<Eigen::Vector2d>& points2d,
                const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                Rigid3d* cam_from_world, Matrix6d* covariance, PoseRefinementStats* stats) {
  options.Check();
  if (stats != nullptr) *stats = PoseRefinementStats();
  if (covariance != nullptr) covariance->setZero();
  if (cam_from_world == nullptr || points2d.size() != points3d.size()) return false;
  std::string why;
  if (!camera.IsValid(&why)) return false;
  if (!cam_from_world->rotation.coeffs().allFinite() || !cam_from_world->translation.allFinite() ||
      cam_from_world->rotation.norm() < 1e-12) {
    return false;
  }

  Eigen::Quaterniond q = cam_from_world->rotation.normalized();
  Eigen::Vector3d t = cam_from_world->translation;

  // Points behind the camera at the start cannot be inliers and would make every
  // evaluation fail: leave them out.
  std::vector<int> used;
  used.reserve(points3d.size());
  for (size_t i = 0; i < points3d.size(); ++i) {
    if (!points2d[i].allFinite() || !points3d[i].allFinite()) return false;
    if ((q * points3d[i] + t).z() > 1e-12) used.push_back(static_cast<int>(i));
  }
  // 6 unknowns and 2 residuals per point: 2N - 6 > 0 degrees of freedom for sigma^2.
  if (used.size() < 4) return false;

  ceres::Problem problem;
  ceres::LossFunction* loss = new ceres::CauchyLoss(options.loss_scale);  // owned by problem
  for (int i : used) {
    auto* cost = new ceres::AutoDiffCostFunction<PoseReprojectionCost, 2, 4, 3>(
        new PoseReprojectionCost(camera, points2d[i], points3d[i]));
    problem.AddResidualBlock(cost, loss, q.coeffs().data(), t.data());
  }
  problem.SetManifold(q.coeffs().data(), new ceres::EigenQuaternionManifold);

  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  q.normalize();
  if (!q.coeffs().allFinite() || !t.allFinite()) return false;

  const Rigid3d refined(q, t);
  double sum_r2 = 0;
  for (int i : used) {
    const Eigen::Vector3d p = refined * points3d[i];
    const Eigen::Vector2d r = camera.NormalizedToImage(p.hnormalized()) - points2d[i];
    sum_r2 += r.squaredNorm();
  }
  *cam_from_world = refined;
  if (stats != nullptr) {
    stats->converged = summary.termination_type == ceres::CONVERGENCE;
    stats->num_iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
    stats->initial_cost = summary.initial_cost;
    stats->final_cost = summary.final_cost;
    stats->rms_reprojection_error = std::sqrt(sum_r2 / static_cast<double>(used.size()));
  }

  if (options.compute_covariance && covariance != nullptr) {
    ceres::Covariance::Options cov_options;
    // Seven parameters: the dense SVD is cheap and reports rank deficiency.
    cov_options.algorithm_type = ceres::DENSE_SVD;
    cov_options.num_threads = 1;
    // Plain least-squares Jacobian: sigma^2 below already measures the inliers' spread, and
    // the Cauchy weights would count it twice.
    cov_options.apply_loss_function = false;
    ceres::Covariance cov(cov_options);
    const double* qp = q.coeffs().data();
    const double* tp = t.data();
    std::vector<std::pair<const double*, const double*>> blocks = {{qp, qp}, {qp, tp}, {tp, tp}};
    Matrix6d tangent_cov;
    // Row-major output; the matrix is symmetric, so the storage order does not matter.
    if (cov.Compute(blocks, &problem) &&
        cov.GetCovarianceMatrixInTangentSpace({qp, tp}, tangent_cov.data())) {
      const double dof = 2.0 * static_cast<double>(used.size()) - 6.0;
      const double sigma2 = sum_r2 / dof;
      const Matrix6d jac = TangentToWorldFromCamJacobian(refined);
      Matrix6d result = sigma2 * jac * tangent_cov * jac.transpose();
      result = 0.5 * (result + result.transpose()).eval();
      if (result.allFinite()) {
        *covariance = result;
        if (stats != nullptr) stats->covariance_valid = true;
      }
    }
  }
  return true;
}

}  // namespace air_hloc
