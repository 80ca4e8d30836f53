#include "air_hloc/pose/trust_model.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

namespace air_hloc {

Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1> TrustEvidence::Features() const {
  Eigen::Matrix<double, kNumFeatures, 1> x;
  x << std::log1p(static_cast<double>(inliers)), inlier_ratio, image_coverage, off_plane,
      depth_spread, std::log1p(static_cast<double>(supporting_images)),
      std::log1p(std::max(0.0, distinct_support)), confidence, map_agreement, view_agreement,
      verified_view;
  return x;
}

const char* TrustEvidence::FeatureName(int i) {
  static const char* const kNames[kNumFeatures] = {
      "log_inliers",   "inlier_ratio",          "image_coverage",       "off_plane",
      "depth_spread",  "log_supporting_images", "log_distinct_support", "confidence",
      "map_agreement", "view_agreement",        "verified_view"};
  return i >= 0 && i < kNumFeatures ? kNames[i] : "?";
}

namespace {

// Fraction of the points farther than their tolerance from the plane that holds the most
// of them (RANSAC over point triples, fixed seed so that a pose's evidence is repeatable).
double OffPlaneFraction(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<double>& tolerance) {
  const int n = static_cast<int>(points.size());
  if (n < 4) return 0;
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> pick(0, n - 1);
  int best_on = 0;
  constexpr int kIterations = 200;
  for (int it = 0; it < kIterations; ++it) {
    const Eigen::Vector3d& a = points[pick(rng)];
    const Eigen::Vector3d& b = points[pick(rng)];
    const Eigen::Vector3d& c = points[pick(rng)];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    const double norm = normal.norm();
    if (!(norm > 1e-9)) continue;
    normal /= norm;
    int on = 0;
    for (int i = 0; i < n; ++i) on += std::abs(normal.dot(points[i] - a)) <= tolerance[i];
    best_on = std::max(best_on, on);
  }
  return 1.0 - static_cast<double>(best_on) / n;
}

// The image-grid cell of a pixel, or -1 outside the image.
int GridCell(const Eigen::Vector2d& uv, const Camera& camera) {
  const double fx = uv.x() / camera.width * TrustEvidence::kGridCols;
  const double fy = uv.y() / camera.height * TrustEvidence::kGridRows;
  // Also false for NaN.
  if (!(fx >= 0 && fy >= 0 && fx < TrustEvidence::kGridCols && fy < TrustEvidence::kGridRows))
    return -1;
  return static_cast<int>(fy) * TrustEvidence::kGridCols + static_cast<int>(fx);
}

// How many of the points fall in each grid cell.
std::vector<int> PointsPerCell(const std::vector<Eigen::Vector2d>& points, const Camera& camera) {
  std::vector<int> count(TrustEvidence::kGridCols * TrustEvidence::kGridRows, 0);
  for (const Eigen::Vector2d& uv : points) {
    const int cell = GridCell(uv, camera);
    if (cell >= 0) ++count[cell];
  }
  return count;
}

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0;
  const size_t i = std::min(values.size() - 1, static_cast<size_t>(q * (values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + i, values.end());
  return values[i];
}

}  // namespace

bool ComputeTrustEvidence(const TrustInputs& inputs, const Camera& camera,
                          const Rigid3d& cam_from_world, double plane_tolerance_m,
                          TrustEvidence* evidence, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = "ComputeTrustEvidence: " + message;
    return false;
  };
  if (evidence == nullptr) return fail("no output");
  if (inputs.inlier_points2d.size() != inputs.inlier_points3d.size())
    return fail("inlier 2D and 3D points differ in count");
  if (!(plane_tolerance_m >= 0)) return fail("plane tolerance must be >= 0");
  std::string why;
  if (!camera.IsValid(&why)) return fail("bad camera: " + why);
  TrustEvidence ev;
  const int n = static_cast<int>(inputs.inlier_points2d.size());
  ev.inliers = n;
  ev.inlier_ratio =
      inputs.num_correspondences > 0 ? std::min(1.0, double(n) / inputs.num_correspondences) : 0;
  ev.distinct_support = inputs.distinct_support;
  ev.confidence = inputs.confidence;

  // Spread over the image, and how much of the predicted view the inliers reach.
  constexpr int kCells = TrustEvidence::kGridCols * TrustEvidence::kGridRows;
  const std::vector<int> inliers_per_cell = PointsPerCell(inputs.inlier_points2d, camera);
  const std::vector<int> predicted_per_cell = PointsPerCell(inputs.predicted_points2d, camera);
  const std::vector<int> verified_per_cell = PointsPerCell(inputs.verified_points2d, camera);
  const std::vector<int> keypoints_per_cell = PointsPerCell(inputs.query_points2d, camera);
  std::vector<char> inlier_cells(kCells), verified_cells(kCells);
  for (int c = 0; c < kCells; ++c) {
    inlier_cells[c] = inliers_per_cell[c] > 0;
    verified_cells[c] = inlier_cells[c] || verified_per_cell[c] > 0;
  }
  ev.image_coverage =
      static_cast<double>(std::count(inlier_cells.begin(), inlier_cells.end(), 1)) / kCells;
  int predicted_cells = 0, reached_cells = 0, shown_cells = 0, verified = 0;
  for (int c = 0; c < kCells; ++c) {
    if (predicted_per_cell[c] < TrustEvidence::kMinCellPredicted) continue;
    ++predicted_cells;
    reached_cells += inlier_cells[c];
    if (keypoints_per_cell[c] < TrustEvidence::kMinCellPredicted) continue;
    ++shown_cells;
    verified += verified_cells[c];
  }
  if (predicted_cells > 0) ev.view_agreement = static_cast<double>(reached_cells) / predicted_cells;
  if (shown_cells > 0) ev.verified_view = static_cast<double>(verified) / shown_cells;

  // Spread in depth, and how much of the support lies off one plane.
  std::vector<double> depths;
  depths.reserve(n);
  for (const Eigen::Vector3d& p : inputs.inlier_points3d)
    depths.push_back((cam_from_world * p).z());
  const double median_depth = Quantile(depths, 0.5);
  if (median_depth > 0) {
    ev.depth_spread = (Quantile(depths, 0.9) - Quantile(depths, 0.1)) / median_depth;
    std::vector<double> tolerance(n);
    for (int i = 0; i < n; ++i)
      tolerance[i] = std::max(plane_tolerance_m, 0.01 * std::max(depths[i], 0.0));
    ev.off_plane = OffPlaneFraction(inputs.inlier_points3d, tolerance);
  }

  ev.map_agreement = inputs.predicted_points2d.empty()
                         ? 0
                         : std::min(1.0, static_cast<double>(inputs.explained_predicted) /
                                             inputs.predicted_points2d.size());
  // Agreement of the matched images.
  for (int count : inputs.image_inliers)
    ev.supporting_images += count >= TrustEvidence::kMinImageSupport;
  ev.image_agreement = inputs.image_inliers.empty() ? 0
                                                    : static_cast<double>(ev.supporting_images) /
                                                          inputs.image_inliers.size();
  *evidence = ev;
  return true;
}

double TrustModel::Score(const TrustEvidence& evidence) const {
  const auto x = evidence.Features();
  const double z = bias + weights.dot((x - mean).cwiseQuotient(scale));
  return 1.0 / (1.0 + std::exp(-z));
}

bool TrustModel::Accepts(const TrustEvidence& evidence, double min_score) const {
  return Score(evidence) >= min_score && evidence.verified_view >= min_verified_view;
}

Matrix6d TrustModel::CalibrateCovariance(const Matrix6d& residual_covariance) const {
  Matrix6d c = covariance_scale * residual_covariance;
  for (int i = 0; i < 3; ++i) c(i, i) += rotation_floor_rad2;
  for (int i = 3; i < 6; ++i) c(i, i) += position_floor_m2;
  return c;
}

bool TrustModel::Validate(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error != nullptr) *error = "trust model: " + what;
    return false;
  };
  if (!mean.allFinite() || !weights.allFinite() || !std::isfinite(bias))
    return fail("non-finite coefficients");
  if (!scale.allFinite() || (scale.array() <= 0).any()) return fail("feature scales must be > 0");
  if (!(min_score >= 0 && min_score <= 1)) return fail("min_score must be in [0, 1]");
  if (!(min_verified_view >= 0 && min_verified_view <= 1))
    return fail("min_verified_view must be in [0, 1]");
  if (!(covariance_scale > 0) || !std::isfinite(covariance_scale))
    return fail("covariance scale must be > 0");
  if (!(rotation_floor_rad2 >= 0) || !(position_floor_m2 >= 0) ||
      !std::isfinite(rotation_floor_rad2) || !std::isfinite(position_floor_m2))
    return fail("covariance floors must be finite and >= 0");
  return true;
}

std::string UnusableTrustModelWarning(const TrustModel& model) {
  if (model.valid || model.unusable_num_features == 0) return "";
  return "the map's trust model uses " + std::to_string(model.unusable_num_features) +
         " features and this build " + std::to_string(TrustEvidence::kNumFeatures) +
         ": it is not applied, so poses from outside the map are rejected only by the "
         "repeated-structure confidence; run air_hloc_calibrate on the map";
}

}  // namespace air_hloc
