#include "air_hloc/eval/metrics.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

namespace air_hloc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string StripColorSuffix(const std::string& name) {
  const size_t pos = name.rfind(".color.");
  return pos == std::string::npos ? name : name.substr(0, pos);
}

}  // namespace

std::vector<RecallThreshold> DefaultRecallThresholds() {
  return {{0.25, 2.0}, {0.5, 5.0}, {5.0, 10.0}};
}

double Median(std::vector<double> values) { return Percentile(std::move(values), 50.0); }

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  p = std::clamp(p, 0.0, 100.0);
  const double position = p / 100.0 * static_cast<double>(values.size() - 1);
  const size_t lower = static_cast<size_t>(std::floor(position));
  const size_t upper = std::min(lower + 1, values.size() - 1);
  const double fraction = position - static_cast<double>(lower);
  return values[lower] + fraction * (values[upper] - values[lower]);
}

EvaluationSummary Summarise(const std::vector<PoseError>& errors,
                            const std::vector<RecallThreshold>& thresholds) {
  EvaluationSummary summary;
  summary.num_queries = static_cast<int>(errors.size());
  summary.thresholds = thresholds;
  std::vector<double> positions, rotations;
  for (const PoseError& e : errors) {
    if (!e.localised) continue;
    positions.push_back(e.position_m);
    rotations.push_back(e.rotation_deg);
  }
  summary.num_localised = static_cast<int>(positions.size());
  auto mean = [](const std::vector<double>& v) {
    if (v.empty()) return kNaN;
    double sum = 0;
    for (double x : v) sum += x;
    return sum / static_cast<double>(v.size());
  };
  summary.mean_position_m = mean(positions);
  summary.mean_rotation_deg = mean(rotations);
  summary.median_position_m = Median(positions);
  summary.median_rotation_deg = Median(rotations);
  for (const RecallThreshold& t : thresholds) {
    int hits = 0;
    for (const PoseError& e : errors) {
      if (e.localised && e.position_m <= t.meters && e.rotation_deg <= t.degrees) ++hits;
    }
    summary.recalls.push_back(
        errors.empty() ? 0.0 : static_cast<double>(hits) / static_cast<double>(errors.size()));
  }
  return summary;
}

bool ComputePoseErrors(const std::vector<PoseResult>& results, const PosedImageSet& ground_truth,
                       std::vector<PoseError>* errors, std::string* error) {
  return ComputePoseErrors(results, {}, ground_truth, errors, error);
}

bool ComputePoseErrors(const std::vector<PoseResult>& results,
                       const std::vector<PoseCovariance>& covariances,
                       const PosedImageSet& ground_truth, std::vector<PoseError>* errors,
                       std::string* error) {
  std::unordered_map<std::string, const PoseCovariance*> covariance_of;
  for (const PoseCovariance& c : covariances) covariance_of[c.name] = &c;
  for (const PoseResult& r : results) covariance_of.erase(r.name);
  if (!covariance_of.empty()) {
    if (error)
      *error = "covariance for '" + covariance_of.begin()->first + "', which has no result";
    return false;
  }
  for (const PoseCovariance& c : covariances) covariance_of[c.name] = &c;
  std::unordered_map<std::string, size_t> by_name;
  std::unordered_map<std::string, size_t> by_stem;
  for (size_t i = 0; i < ground_truth.images.size(); ++i) {
    const PosedImage& image = ground_truth.images[i];
    if (!image.has_pose) {
      if (error) *error = "ground-truth image " + image.name + " has no pose";
      return false;
    }
    by_name[image.name] = i;
    by_stem[StripColorSuffix(image.name)] = i;
  }
  std::vector<const PoseResult*> matched(ground_truth.images.size(), nullptr);
  for (const PoseResult& r : results) {
    size_t index;
    if (const auto it = by_name.find(r.name); it != by_name.end()) {
      index = it->second;
    } else if (const auto stem = by_stem.find(r.name); stem != by_stem.end()) {
      index = stem->second;
    } else {
      if (error) *error = "result for '" + r.name + "', which is not a ground-truth query";
      return false;
    }
    if (matched[index] != nullptr) {
      if (error) *error = "two results for query " + ground_truth.images[index].name;
      return false;
    }
    matched[index] = &r;
  }
  errors->clear();
  errors->reserve(ground_truth.images.size());
  for (size_t i = 0; i < ground_truth.images.size(); ++i) {
    PoseError e;
    e.name = ground_truth.images[i].name;
    if (matched[i] != nullptr) {
      e.localised = true;
      e.position_m =
          PositionErrorMeters(ground_truth.images[i].cam_from_world, matched[i]->cam_from_world);
      e.rotation_deg =
          RotationErrorDegrees(ground_truth.images[i].cam_from_world, matched[i]->cam_from_world);
      if (const auto c = covariance_of.find(matched[i]->name); c != covariance_of.end()) {
        e.has_covariance = true;
        e.nees =
            Nees(PoseErrorVector(ground_truth.images[i].cam_from_world, matched[i]->cam_from_world),
                 c->second->covariance);
      }
    }
    errors->push_back(std::move(e));
  }
  return true;
}

Eigen::Matrix<double, 6, 1> PoseErrorVector(const Rigid3d& cam_from_world_gt,
                                            const Rigid3d& cam_from_world_est) {
  const Eigen::Quaterniond world_from_cam_gt = cam_from_world_gt.rotation.inverse();
  const Eigen::Quaterniond world_from_cam_est = cam_from_world_est.rotation.inverse();
  const Eigen::AngleAxisd delta((world_from_cam_est * world_from_cam_gt.inverse()).normalized());
  Eigen::Matrix<double, 6, 1> e;
  e.head<3>() = delta.angle() * delta.axis();
  e.tail<3>() = ProjectionCenter(cam_from_world_est) - ProjectionCenter(cam_from_world_gt);
  return e;
}

double Nees(const Eigen::Matrix<double, 6, 1>& error,
            const Eigen::Matrix<double, 6, 6>& covariance) {
  const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(covariance);
  if (llt.info() != Eigen::Success || !covariance.allFinite())
    return std::numeric_limits<double>::infinity();
  return error.dot(llt.solve(error));
}

NeesSummary SummariseNees(const std::vector<PoseError>& errors) {
  NeesSummary s;
  std::vector<double> nees;
  for (const PoseError& e : errors) {
    s.num_localised += e.localised;
    if (e.localised && e.has_covariance) nees.push_back(e.nees);
  }
  s.num_with_covariance = static_cast<int>(nees.size());
  int inside = 0;
  for (double v : nees) inside += v <= kChi2Dof6Quantile95;
  s.inside_95 = nees.empty() ? kNaN : static_cast<double>(inside) / nees.size();
  s.median = Percentile(nees, 50);
  s.p95 = Percentile(nees, 95);
  return s;
}

}  // namespace air_hloc
