// What the localiser (localiser.h) reports for one query.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/refine.h"
#include "air_hloc/pose/trust_model.h"
#include "air_hloc/retrieval/air.h"

namespace air_hloc {

enum class LocaliseStatus {
  kBadInput,      // the query could not be used (LocaliseResult::message says why)
  kSkipped,       // the caller stopped it after retrieval
  kNotLocalised,  // it ran, and no pose passed every check
  kLocalised,     // the pose is trusted
};

// "bad_input", "skipped", "not_localised", "localised".
const char* LocaliseStatusName(LocaliseStatus status);

// A pose from PnP on the 2D-3D correspondences of some pairs, and the evidence for it.
struct PoseEstimate {
  Rigid3d cam_from_world;
  // See refine.h for the convention; with the map's trust model, scaled and floored.
  // Meaningful only when covariance_valid: false when it was not requested or could not
  // be computed (rank deficient), and then it says nothing (it is not "perfect").
  Matrix6d covariance = Matrix6d::Zero();
  bool covariance_valid = false;
  int num_matches = 0;          // 2D-2D matches over the pairs
  int num_correspondences = 0;  // 2D-3D
  int num_inliers = 0;
  int num_guided = 0;  // 2D-3D correspondences added by guided matching
  // Inliers of the best competing pose (ambiguity check), 0 if none or disabled.
  int runner_up_inliers = 0;
  // Distinctive support (PoseConfidenceOptions) of the pose and of the competing pose, and
  // confidence = support / (support + runner-up support + min_distinct_support) in [0, 1).
  // Filled when the check ran, also when it made the query "not confident"; then
  // cam_from_world holds the unrefined pose that was rejected.
  double distinct_support = 0;
  double runner_up_support = 0;
  double confidence = 0;
};

struct StageTimes {
  double features_ms = 0;   // runtime 1
  double retrieval_ms = 0;  // runtime 2
  double matching_ms = 0;   // runtime 3
  double pose_ms = 0;       // runtime 4
  double total_ms() const { return features_ms + retrieval_ms + matching_ms + pose_ms; }
};

struct LocaliseResult {
  LocaliseStatus status = LocaliseStatus::kNotLocalised;
  std::string message;  // why not localised, or empty
  bool localised() const { return status == LocaliseStatus::kLocalised; }

  // Retrieval and AIR's decision.
  double score = 0;
  Difficulty difficulty = Difficulty::kHard;
  int k = 0;
  int k_star = 0;
  // Top-k image indices, best first, then the deeper ranks an escalation beyond k matched.
  std::vector<int> retrieved;
  std::vector<float> retrieved_similarities;
  bool prior_used = false;  // retrieval was re-ranked by LocaliseOverrides::prior
  int prior_demoted = 0;    // retrieved images the prior moved behind the others

  // Matching.
  int pairs_matched = 0;
  bool escalated = false;  // k* pairs gave no (verified) pose; the rest of the top k were matched
  int escalated_beyond_k = 0;  // then no strong pose: escalations to 2k, 3k, ... (options.h)
  // Not localised with the map's keypoint budget, so extracted again with the larger one
  // (ReextractOptions); the numbers are the second pass's, times and pairs both passes'.
  bool reextracted = false;

  // The pose: the published one when localised; otherwise whatever was estimated (zeros
  // when nothing was).
  PoseEstimate pose;
  // Evidence of the localised pose, and the map's in-map score of it (-1 without a trust
  // model in the map; scored also with TrustOptions::use_map_model off). Filled for poses
  // that passed the confidence rule.
  TrustEvidence trust;
  double trust_score = -1;
  // Squared Mahalanobis distance of the pose from LocaliseOverrides::prior (-1: no prior,
  // or the pose was not assessed), and whether that agreement localised a pose the trust
  // model rejected (TrustOptions::prior_support).
  double prior_mahalanobis2 = -1;
  bool prior_supported = false;

  StageTimes times;
};

}  // namespace air_hloc
