#include "air_hloc/pose/pose_confidence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "air_hloc/pose/absolute_pose.h"

namespace air_hloc {

void PoseConfidenceOptions::Check() const {
  // Written so that NaN fails every test; infinities are nonsense for all of them too.
  for (double v : {distinct_similarity, min_separation_px, min_distinct_support, ambiguity_ratio,
                   ambiguity_min_distance, ambiguity_min_angle, min_confidence}) {
    if (!std::isfinite(v))
      throw std::invalid_argument("PoseConfidenceOptions: every threshold must be finite");
  }
  if (!(distinct_similarity > -1 && distinct_similarity <= 1))
    throw std::invalid_argument("PoseConfidenceOptions: distinct_similarity must be in (-1, 1]");
  if (!(min_separation_px >= 0))
    throw std::invalid_argument("PoseConfidenceOptions: min_separation_px must be >= 0");
  if (!(min_distinct_support >= 0))
    throw std::invalid_argument("PoseConfidenceOptions: min_distinct_support must be >= 0");
  if (!(ambiguity_ratio >= 0 && ambiguity_ratio <= 1))
    throw std::invalid_argument("PoseConfidenceOptions: ambiguity_ratio must be in [0, 1]");
  if (!(ambiguity_min_distance >= 0 && ambiguity_min_angle >= 0))
    throw std::invalid_argument("PoseConfidenceOptions: ambiguity thresholds must be >= 0");
  if (min_inliers < 4)
    throw std::invalid_argument("PoseConfidenceOptions: min_inliers must be >= 4");
  if (!(min_confidence >= 0 && min_confidence < 1))
    throw std::invalid_argument("PoseConfidenceOptions: min_confidence must be in [0, 1)");
}

void DistinctivenessWeights(const LocalFeatures& query, const std::vector<int>& keypoints,
                            double min_similarity, double min_separation_px,
                            std::vector<double>* weights) {
  weights->assign(keypoints.size(), 1.0);
  const int n = query.size();
  const int dim = static_cast<int>(query.descriptors.cols());
  if (keypoints.empty() || n == 0 || dim == 0) return;
  const float min_sim = static_cast<float>(min_similarity);
  const float min_sep2 = static_cast<float>(min_separation_px * min_separation_px);
  // Blocks of rows bound the similarity matrix's memory (block x n floats).
  constexpr int kBlock = 256;
  DescriptorMatrix block;
  for (size_t start = 0; start < keypoints.size(); start += kBlock) {
    const int rows = static_cast<int>(std::min<size_t>(kBlock, keypoints.size() - start));
    block.resize(rows, dim);
    for (int r = 0; r < rows; ++r) block.row(r) = query.descriptors.row(keypoints[start + r]);
    const Eigen::MatrixXf sims = block * query.descriptors.transpose();
    for (int r = 0; r < rows; ++r) {
      const int k = keypoints[start + r];
      const float x = query.keypoints(k, 0), y = query.keypoints(k, 1);
      int repeats = 0;
      for (int j = 0; j < n; ++j) {
        if (sims(r, j) < min_sim || j == k) continue;
        const float dx = query.keypoints(j, 0) - x, dy = query.keypoints(j, 1) - y;
        if (dx * dx + dy * dy > min_sep2) ++repeats;
      }
      (*weights)[start + r] = 1.0 / (1 + repeats);
    }
  }
}

namespace {

// The inputs' sizes and indices against each other; false with a message in *message.
bool CheckConfidenceInputs(const LocalFeatures& query, const std::vector<Eigen::Vector2d>& points2d,
                           const std::vector<Eigen::Vector3d>& points3d,
                           const std::vector<int>& query_idx, const Camera& camera,
                           const std::vector<int>& best_inliers, std::string* message) {
  const size_t num = points2d.size();
  if (points3d.size() != num || query_idx.size() != num) {
    *message = "points2d, points3d and query_idx differ in size";
    return false;
  }
  if (query.descriptors.rows() != query.keypoints.rows()) {
    *message = "query keypoints and descriptors differ in count";
    return false;
  }
  for (int q : query_idx) {
    if (q < 0 || q >= query.size()) {
      *message = "query index " + std::to_string(q) + " out of range";
      return false;
    }
  }
  for (int i : best_inliers) {
    if (i < 0 || static_cast<size_t>(i) >= num) {
      *message = "inlier index " + std::to_string(i) + " out of range";
      return false;
    }
  }
  try {
    camera.Check();
  } catch (const std::invalid_argument& e) {
    *message = std::string("bad camera: ") + e.what();
    return false;
  }
  return true;
}

// The second pose: correspondences the best one does not explain can still hold a
// complete, different pose (another copy of what the query sees). Its inliers are empty
// when there is none far enough from the best; *distance and *angle are from the best.
void FindSecondPose(const PoseConfidenceOptions& options, const RansacOptions& ransac,
                    const std::vector<Eigen::Vector2d>& points2d,
                    const std::vector<Eigen::Vector3d>& points3d, const Camera& camera,
                    const Rigid3d& best, const std::vector<int>& best_inliers, Rigid3d* second,
                    std::vector<int>* second_inliers, double* distance, double* angle) {
  if (!(options.ambiguity_ratio > 0)) return;
  const size_t num = points2d.size();
  std::vector<char> taken(num, 0);
  for (int i : best_inliers) taken[i] = 1;
  std::vector<Eigen::Vector2d> rest2d;
  std::vector<Eigen::Vector3d> rest3d;
  for (size_t i = 0; i < num; ++i) {
    if (taken[i]) continue;
    rest2d.push_back(points2d[i]);
    rest3d.push_back(points3d[i]);
  }
  std::vector<int> rest_inliers;
  RansacOptions second_ransac = ransac;
  second_ransac.seed += 1;
  if (static_cast<int>(rest2d.size()) >= options.min_inliers &&
      EstimateAbsolutePose(second_ransac, rest2d, rest3d, camera, second, &rest_inliers, nullptr) &&
      static_cast<int>(rest_inliers.size()) >= options.min_inliers) {
    *distance = PositionErrorMeters(best, *second);
    *angle = RotationErrorDegrees(best, *second);
    if (*distance > options.ambiguity_min_distance || *angle > options.ambiguity_min_angle) {
      // Its support counts everything it explains, as the best pose's inliers do.
      *second_inliers =
          ExplainedCorrespondences(*second, points2d, points3d, camera, ransac.max_error);
    }
  }
}

// Distinctive support of the best and the second pose: each query keypoint either pose
// explains is weighed by its distinctiveness, and counts once per pose, however many 3D
// points it matched.
void DistinctiveSupport(const PoseConfidenceOptions& options, const LocalFeatures& query,
                        const std::vector<int>& query_idx, const std::vector<int>& best_inliers,
                        const std::vector<int>& second_inliers, double* best_support,
                        double* second_support) {
  std::vector<int> slot(query.size(), -1);
  std::vector<int> keypoints;
  for (const std::vector<int>* set : {&best_inliers, &second_inliers}) {
    for (int i : *set) {
      const int q = query_idx[i];
      if (slot[q] >= 0) continue;
      slot[q] = static_cast<int>(keypoints.size());
      keypoints.push_back(q);
    }
  }
  std::vector<double> weights;
  DistinctivenessWeights(query, keypoints, options.distinct_similarity, options.min_separation_px,
                         &weights);
  auto support = [&](const std::vector<int>& inliers) {
    std::vector<char> counted(keypoints.size(), 0);
    double sum = 0;
    for (int i : inliers) {
      const int s = slot[query_idx[i]];
      if (counted[s]) continue;
      counted[s] = 1;
      sum += weights[s];
    }
    return sum;
  };
  *best_support = support(best_inliers);
  *second_support = second_inliers.empty() ? 0.0 : support(second_inliers);
}

}  // namespace

void JudgePoseConfidence(const PoseConfidenceOptions& options, double distance, double angle,
                         PoseConfidence* out) {
  char buf[200];
  // The comparisons below are written so that a NaN fails them (not confident).
  if (!(out->distinct_support >= options.min_distinct_support)) {
    std::snprintf(buf, sizeof(buf),
                  "too little distinctive support (%.1f < %.1f): the pose rests on repeated "
                  "texture",
                  out->distinct_support, options.min_distinct_support);
    out->reason = buf;
    return;
  }
  if (!(out->distinct_support > 0)) {
    // With min_distinct_support = 0 the confidence would be 0 / 0.
    out->reason = "no distinctive support (no inliers)";
    return;
  }
  out->confidence = out->distinct_support /
                    (out->distinct_support + out->runner_up_support + options.min_distinct_support);
  if (out->has_runner_up &&
      !(out->runner_up_support < options.ambiguity_ratio * out->distinct_support)) {
    std::snprintf(buf, sizeof(buf),
                  "ambiguous: a second pose %.2f m / %.1f deg away has distinctive support "
                  "%.1f against %.1f",
                  distance, angle, out->runner_up_support, out->distinct_support);
    out->reason = buf;
    return;
  }
  if (!(out->confidence >= options.min_confidence)) {
    std::snprintf(
        buf, sizeof(buf), "low confidence %.2f < %.2f (distinctive support %.1f, runner-up %.1f)",
        out->confidence, options.min_confidence, out->distinct_support, out->runner_up_support);
    out->reason = buf;
    return;
  }
  out->confident = true;
}

bool AssessPoseConfidence(const PoseConfidenceOptions& options, const RansacOptions& ransac,
                          const LocalFeatures& query, const std::vector<Eigen::Vector2d>& points2d,
                          const std::vector<Eigen::Vector3d>& points3d,
                          const std::vector<int>& query_idx, const Camera& camera,
                          const Rigid3d& best, const std::vector<int>& best_inliers,
                          PoseConfidence* out, std::string* error) {
  options.Check();
  ransac.Check();
  auto fail = [&](const std::string& message) {
    if (error != nullptr) *error = "AssessPoseConfidence: " + message;
    return false;
  };
  if (out == nullptr) return fail("no output");
  *out = PoseConfidence();
  std::string message;
  if (!CheckConfidenceInputs(query, points2d, points3d, query_idx, camera, best_inliers,
                             &message)) {
    return fail(message);
  }

  std::vector<int> second_inliers;
  Rigid3d second;
  double distance = 0, angle = 0;
  FindSecondPose(options, ransac, points2d, points3d, camera, best, best_inliers, &second,
                 &second_inliers, &distance, &angle);
  double best_support = 0, second_support = 0;
  DistinctiveSupport(options, query, query_idx, best_inliers, second_inliers, &best_support,
                     &second_support);

  out->chose_runner_up = !second_inliers.empty() && second_support > best_support;
  out->has_runner_up = !second_inliers.empty();
  if (out->chose_runner_up) {
    out->cam_from_world = second;
    out->inliers = std::move(second_inliers);
    out->distinct_support = second_support;
    out->runner_up_cam_from_world = best;
    out->runner_up_inliers = static_cast<int>(best_inliers.size());
    out->runner_up_support = best_support;
  } else {
    out->cam_from_world = best;
    out->inliers = best_inliers;
    out->distinct_support = best_support;
    if (out->has_runner_up) {
      out->runner_up_cam_from_world = second;
      out->runner_up_inliers = static_cast<int>(second_inliers.size());
      out->runner_up_support = second_support;
    }
  }
  JudgePoseConfidence(options, distance, angle, out);
  return true;
}

}  // namespace air_hloc
