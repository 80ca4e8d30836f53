#include "air_hloc/map/triangulation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Dense>
#include <ceres/ceres.h>

#include "air_hloc/geometry/camera_projection.h"

namespace air_hloc {
namespace {

struct PreparedObservation {
  int index;  // into the input track
  const Camera* camera;
  Eigen::Matrix3d rotation;  // cam_from_world
  Eigen::Vector3d translation;
  Eigen::Vector3d center;  // camera centre in the world
  Eigen::Vector2d pixel;
  Eigen::Vector2d normalized;  // undistorted
};

// Linear triangulation (DLT) on undistorted normalised points, in the inhomogeneous form
// A [x; 1] = 0 solved by least squares. The world origin is moved to `origin` (near the
// cameras) and each row normalised, so the 3x3 normal equations stay well conditioned;
// a point near infinity makes them singular, which is reported as failure.
bool TriangulateDlt(const std::vector<PreparedObservation>& obs, const std::vector<int>& active,
                    const Eigen::Vector3d& origin, Eigen::Vector3d* xyz) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (int k : active) {
    const PreparedObservation& o = obs[k];
    const Eigen::Vector3d t = o.rotation * origin + o.translation;
    for (int r = 0; r < 2; ++r) {
      Eigen::Vector3d row =
          o.normalized[r] * o.rotation.row(2).transpose() - o.rotation.row(r).transpose();
      double rhs = o.normalized[r] * t.z() - t[r];
      const double norm = std::sqrt(row.squaredNorm() + rhs * rhs);
      if (!(norm > 0)) continue;
      row /= norm;
      rhs /= norm;
      ata.noalias() += row * row.transpose();
      atb += row * rhs;
    }
  }
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(ata);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-14)) return false;
  *xyz = origin - ldlt.solve(atb);
  return xyz->allFinite();
}

// Reprojection error in px through the full camera model; infinity behind the camera.
double ReprojectionError(const PreparedObservation& o, const Eigen::Vector3d& xyz) {
  const Eigen::Vector3d p = o.rotation * xyz + o.translation;
  if (!(p.z() > std::numeric_limits<double>::epsilon())) {
    return std::numeric_limits<double>::infinity();
  }
  const double e = (o.camera->NormalizedToImage(p.hnormalized()) - o.pixel).norm();
  return std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
}

// Largest angle (deg) between the viewing rays of the kept observations.
double MaxTriangulationAngle(const std::vector<PreparedObservation>& obs,
                             const std::vector<int>& active, const Eigen::Vector3d& xyz) {
  std::vector<Eigen::Vector3d> rays;
  rays.reserve(active.size());
  for (int k : active) rays.push_back((xyz - obs[k].center).normalized());
  double min_cos = 1.0;
  for (size_t i = 0; i < rays.size(); ++i) {
    for (size_t j = i + 1; j < rays.size(); ++j) min_cos = std::min(min_cos, rays[i].dot(rays[j]));
  }
  return std::acos(std::clamp(min_cos, -1.0, 1.0)) * 180.0 / M_PI;
}

struct PointReprojectionCost {
  explicit PointReprojectionCost(const PreparedObservation& o)
      : model(o.camera->model),
        params(o.camera->params.data()),
        rotation(o.rotation),
        translation(o.translation),
        pixel(o.pixel) {}

  template <typename T>
  bool operator()(const T* const xyz_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> xyz(xyz_ptr);
    const Eigen::Matrix<T, 3, 1> p = rotation.cast<T>() * xyz + translation.cast<T>();
    return ReprojectionResidual(model, params, p, pixel, residual);
  }

  CameraModel model;
  const double* params;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  Eigen::Vector2d pixel;
};

bool RefinePoint(const TriangulationOptions& options, const std::vector<PreparedObservation>& obs,
                 const std::vector<int>& active, Eigen::Vector3d* xyz) {
  ceres::Problem problem;
  ceres::LossFunction* loss = new ceres::HuberLoss(options.refine_loss_scale);
  for (int k : active) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PointReprojectionCost, 2, 3>(
                                 new PointReprojectionCost(obs[k])),
                             loss, xyz->data());
  }
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_QR;
  solver_options.max_num_iterations = 20;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  return summary.IsSolutionUsable() && xyz->allFinite();
}

}  // namespace

void TriangulationOptions::Check() const {
  if (!(max_reprojection_error > 0)) {
    throw std::invalid_argument("TriangulationOptions: max_reprojection_error must be > 0");
  }
  if (!(min_triangulation_angle >= 0 && min_triangulation_angle < 180)) {
    throw std::invalid_argument(
        "TriangulationOptions: min_triangulation_angle must be in [0, 180)");
  }
  if (min_track_length < 2) {
    throw std::invalid_argument("TriangulationOptions: min_track_length must be >= 2");
  }
  if (!(refine_loss_scale > 0)) {
    throw std::invalid_argument("TriangulationOptions: refine_loss_scale must be > 0");
  }
}

bool TriangulateTrack(const TriangulationOptions& options,
                      const std::vector<TrackObservation>& track, TriangulationResult* result) {
  options.Check();
  if (result == nullptr) return false;
  *result = TriangulationResult();
  if (static_cast<int>(track.size()) < options.min_track_length) return false;

  std::vector<PreparedObservation> obs;
  obs.reserve(track.size());
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < track.size(); ++i) {
    const TrackObservation& t = track[i];
    if (t.camera == nullptr || !t.pixel.allFinite() || !t.cam_from_world.translation.allFinite() ||
        !t.cam_from_world.rotation.coeffs().allFinite() ||
        t.cam_from_world.rotation.norm() < 1e-12) {
      return false;
    }
    std::string why;
    if (!t.camera->IsValid(&why)) return false;
    PreparedObservation o;
    o.index = static_cast<int>(i);
    o.camera = t.camera;
    o.rotation = t.cam_from_world.rotation.normalized().toRotationMatrix();
    o.translation = t.cam_from_world.translation;
    o.center = -o.rotation.transpose() * o.translation;
    o.pixel = t.pixel;
    o.normalized = t.camera->ImageToNormalized(t.pixel);
    if (!o.normalized.allFinite()) continue;  // cannot be undistorted: an outlier
    origin += o.center;
    obs.push_back(o);
  }
  if (static_cast<int>(obs.size()) < options.min_track_length) return false;
  origin /= static_cast<double>(obs.size());

  // Re-triangulate without the worst observation until every kept one reprojects within
  // the threshold in front of its camera.
  std::vector<int> active(obs.size());
  for (size_t k = 0; k < obs.size(); ++k) active[k] = static_cast<int>(k);
  Eigen::Vector3d xyz;
  std::vector<double> errors;
  while (true) {
    if (static_cast<int>(active.size()) < options.min_track_length) return false;
    if (!TriangulateDlt(obs, active, origin, &xyz)) return false;
    errors.resize(active.size());
    int worst = 0;
    for (size_t k = 0; k < active.size(); ++k) {
      errors[k] = ReprojectionError(obs[active[k]], xyz);
      if (errors[k] > errors[worst]) worst = static_cast<int>(k);
    }
    if (errors[worst] <= options.max_reprojection_error) break;
    active.erase(active.begin() + worst);
  }

  if (MaxTriangulationAngle(obs, active, xyz) < options.min_triangulation_angle) return false;

  if (options.refine) {
    Eigen::Vector3d refined = xyz;
    if (RefinePoint(options, obs, active, &refined)) {
      // Least squares may trade one observation's error for the others': keep the refined
      // point only if every observation still passes.
      bool ok = true;
      std::vector<double> refined_errors(active.size());
      for (size_t k = 0; k < active.size() && ok; ++k) {
        refined_errors[k] = ReprojectionError(obs[active[k]], refined);
        ok = refined_errors[k] <= options.max_reprojection_error;
      }
      if (ok) {
        xyz = refined;
        errors.swap(refined_errors);
      }
    }
  }

  result->xyz = xyz;
  double sum = 0;
  for (size_t k = 0; k < active.size(); ++k) {
    result->inlier_observations.push_back(obs[active[k]].index);
    sum += errors[k];
  }
  result->mean_reprojection_error = sum / static_cast<double>(active.size());
  return true;
}

}  // namespace air_hloc
