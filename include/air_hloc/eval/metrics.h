// Accuracy metrics of the paper: ATE (camera-centre distance, m), ARE (2 acos|q_gt^-1 q|,
// deg), their mean and median, and recall at (m, deg) thresholds.
#pragma once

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

// NaN for an empty input.
double Median(std::vector<double> values);
// p in [0, 100] (clamped), linear interpolation between order statistics; NaN when empty.
double Percentile(std::vector<double> values, double p);

}  // namespace air_hloc
