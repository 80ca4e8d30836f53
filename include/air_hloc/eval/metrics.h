// Accuracy metrics of the paper: ATE (camera-centre distance, m), ARE (2 acos|q_gt^-1 q|,
// deg), their mean and median, and recall at (m, deg) thresholds.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/dataset/seven_scenes.h"

namespace air_hloc {

struct PoseError {
  std::string name;
  bool localised = false;
  double position_m = 0;
  double rotation_deg = 0;
  // With covariances: whether the result had one, and its NEES against the truth.
  bool has_covariance = false;
  double nees = 0;
};

struct RecallThreshold {
  double meters;
  double degrees;
};

// (0.25 m, 2 deg), (0.5 m, 5 deg), (5 m, 10 deg).
std::vector<RecallThreshold> DefaultRecallThresholds();

struct EvaluationSummary {
  int num_queries = 0;
  int num_localised = 0;
  // Over localised queries only (NaN when none is localised); unlocalised ones count as
  // failures in the recalls.
  double mean_position_m = 0;
  double median_position_m = 0;
  double mean_rotation_deg = 0;
  double median_rotation_deg = 0;
  std::vector<RecallThreshold> thresholds;
  std::vector<double> recalls;  // fractions in [0, 1] over all queries
};

EvaluationSummary Summarise(const std::vector<PoseError>& errors,
                            const std::vector<RecallThreshold>& thresholds);

// Errors of the results against the ground truth, one per ground-truth query (queries
// missing from results are unlocalised). Fails if a result names an unknown query, a query
// twice, or a ground-truth image has no pose. A result may name a query with or without its
// ".color.jpg" suffix.
bool ComputePoseErrors(const std::vector<PoseResult>& results, const PosedImageSet& ground_truth,
                       std::vector<PoseError>* errors, std::string* error);
// The same, with each result's covariance (matched by the result's name; a covariance for
// a name without a result is an error) and its NEES (see Nees below).
bool ComputePoseErrors(const std::vector<PoseResult>& results,
                       const std::vector<PoseCovariance>& covariances,
                       const PosedImageSet& ground_truth, std::vector<PoseError>* errors,
                       std::string* error);

// Consistency of the covariances: of the localised queries, how many had one, and the
// fraction of those inside their own 95 % ellipsoid (NEES <= kChi2Dof6Quantile95; 0.95 for
// a consistent covariance). NaN fields when none had one.
struct NeesSummary {
  int num_localised = 0;
  int num_with_covariance = 0;
  double inside_95 = 0;
  double median = 0;
  double p95 = 0;
};
NeesSummary SummariseNees(const std::vector<PoseError>& errors);

// NaN for an empty input.
double Median(std::vector<double> values);
// p in [0, 100] (clamped), linear interpolation between order statistics; NaN when empty.
double Percentile(std::vector<double> values, double p);

// Error of an estimated pose in the covariance convention of refine.h: [dtheta, dc] with
// world_from_cam_est = (Exp(dtheta) * R_wc_gt, c_gt + dc), rad and m.
Eigen::Matrix<double, 6, 1> PoseErrorVector(const Rigid3d& cam_from_world_gt,
                                            const Rigid3d& cam_from_world_est);

// Normalised estimation error squared e^T C^-1 e; +inf when C is not positive definite.
double Nees(const Eigen::Matrix<double, 6, 1>& error,
            const Eigen::Matrix<double, 6, 6>& covariance);

// The 95 % quantile of chi-square with 6 degrees of freedom: a consistent covariance holds
// 95 % of its errors within Nees <= this.
constexpr double kChi2Dof6Quantile95 = 12.591587;

}  // namespace air_hloc
