// The AIR-HLoc pipeline for one query: features -> retrieval and AIR -> matching ->
// 2D-3D -> pose. No ROS here; the node and the CLI both call this.
#pragma once

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "air_hloc/features/backend.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/features/sift.h"
#include "air_hloc/map/map.h"
#include "air_hloc/pose/lo_ransac.h"
#include "air_hloc/pose/pose_confidence.h"
#include "air_hloc/pose/refine.h"
#include "air_hloc/pose/trust_model.h"
#include "air_hloc/retrieval/air.h"
#include "air_hloc/retrieval/global_descriptor.h"
#include "air_hloc/retrieval/index.h"

namespace air_hloc {

struct EarlyExitOptions {
  // Match retrieved images in rank order and stop once a verified pose exists. On by
  // default, as every front end runs it; the sweep and calibration choose explicitly.
  bool enabled = true;
  // A pose counts as verified with at least this many RANSAC inliers...
  int min_inliers = 60;
  // ...and when the next image's matches agree with it: at least this fraction of that
  // image's correspondences reproject within the RANSAC threshold.
  double min_next_inlier_ratio = 0.3;
  // ...and at least this many of them agree.
  int min_next_agreeing = 12;
  // ...and the candidate is confident (LocaliseResult::confidence): stopping on a pose
  // whose runner-up is close would lock in a repeated-structure mistake.
  double min_confidence = 0.75;
  // Images matched per step (in parallel). Fixed rather than the thread count, so that the
  // pairs matched and the pose do not depend on the machine: on an 8-core board a batch
  // of 8 would match all of k* = 5 before the first check.
  int batch_size = 2;

  void Check() const;
};

// Guided matching (beyond the paper): once AIR has a pose, the 3D points seen by the top-k
// retrieved images are projected into the query and matched to query keypoints near them,
// and the pose is refined on all inliers. A projection-bounded search costs a fraction of a
// full descriptor matching, so the pairs that AIR and early exit skip still add accuracy.
struct GuidedMatchingOptions {
  bool enabled = true;
  // Search radius around each projected point. The pose is already verified, so true
  // matches land within a pixel or two; on gallery/street 2 px gave a lower median error
  // than 3-6 px (wider radii admit near-duplicates that the ratio test keeps).
  double radius_px = 2.0;
  double ratio = 0.8;           // Lowe ratio: best against second-best candidate distance
  double min_similarity = 0.7;  // descriptor dot-product floor for a guided match

  void Check() const;
};

// Out-of-map rejection and covariance calibration with the map's TrustModel
// (pose/trust_model.h). Maps without one keep the confidence rule alone.
struct TrustOptions {
  // Use the map's model when it has one: a pose scoring below its min_score is not
  // localised, and the covariance gets the model's scale and floor.
  bool use_map_model = true;
  // Overrides the map's min_score when >= 0 (for benchmarks of the trade-off).
  double min_score = -1;
  // Inliers within this distance (or 1 % of their depth, if larger) of a plane lie on it.
  double plane_tolerance_m = 0.02;

  void Check() const;
};

// Retrieval with a predicted pose (the VIO through the current correction): retrieved
// images whose camera is far from the prediction are demoted behind the others, keeping
// their order, so that AIR's score, k* and the matched pairs come from images of the
// predicted place. Global retrieval when no prior is given.
struct PriorRetrievalOptions {
  // Demoted: camera centre farther than max_distance_m + 3 sigma_position from the
  // predicted centre, or optical axis more than max_angle_deg + 3 sigma_rotation away.
  // The shared datasets' queries lie up to about 2 m from the nearest mapping camera.
  double max_distance_m = 3.0;
  double max_angle_deg = 60.0;

  void Check() const;
};

// A predicted cam_from_world and its covariance (refine.h's convention).
struct PosePrior {
  Rigid3d cam_from_world;
  Matrix6d covariance = Matrix6d::Zero();
};

// Per-query changes to the localiser's options, applied to one Localise call without
// touching the localiser (so that one localiser serves concurrent calls).
struct LocaliseOverrides {
  // > 0: retrieve this many images instead of options.air.k (clamped to the map's images,
  // as k is); AIR then picks k* of them as usual.
  int k = 0;
  // The VIO's prediction; re-ranks retrieval (PriorRetrievalOptions).
  std::optional<PosePrior> prior;
  // Images left out of retrieval (one flag per map image; empty: none). For
  // air_hloc_calibrate's held-out pseudo-queries.
  std::vector<bool> excluded_images;
};

struct LocaliserOptions {
  AirOptions air;
  MatcherOptions matcher;
  RansacOptions ransac;
  PoseRefinementOptions refine;
  EarlyExitOptions early_exit;
  GuidedMatchingOptions guided;  // AIR mode only; fixed mode stays plain HLoc
  // Use the map's calibrated thresholds (when it has them) instead of air.gamma_*.
  bool use_calibrated_thresholds = true;
  // AIR only (beyond the paper): a query that its k* images do not localise is matched
  // against the rest of the top k, so AIR loses no query that HLoc's k would localise; only
  // queries that fail anyway pay for the full k.
  bool escalate_on_failure = true;
  // With early exit as well: a query whose candidates never verified before k* (the next
  // image kept disagreeing) is matched against the rest of the top k too. Such a pose may
  // rest on a repeated structure that only more images expose.
  bool escalate_unverified = true;
  // Fewer RANSAC inliers than confidence.min_inliers: not localised. The confidence
  // against repeated structure (pose/pose_confidence.h) counts support in distinct
  // appearances, and a second pose from the correspondences the first leaves unexplained
  // competes with it; disabled when both confidence.ambiguity_ratio and
  // confidence.min_distinct_support are 0.
  PoseConfidenceOptions confidence;
  TrustOptions trust;
  PriorRetrievalOptions prior;
  // Matching threads for the k* pairs; 0: hardware concurrency.
  int num_threads = 0;
  // Query-side model files for maps whose backends need them (features/backend.h).
  BackendOptions backends;

  void Check() const;  // Throws std::invalid_argument.
};

struct StageTimes {
  double features_ms = 0;   // runtime 1
  double retrieval_ms = 0;  // runtime 2
  double matching_ms = 0;   // runtime 3
  double pose_ms = 0;       // runtime 4
  double total_ms() const { return features_ms + retrieval_ms + matching_ms + pose_ms; }
};

struct LocaliseResult {
  bool success = false;
  std::string message;  // why not localised, or empty
  Rigid3d cam_from_world;
  // See refine.h for the convention; with the map's trust model, scaled and floored.
  // Meaningful only when covariance_valid: false when it was not requested or could not
  // be computed (rank deficient), and then it says nothing (it is not "perfect").
  Matrix6d covariance = Matrix6d::Zero();
  bool covariance_valid = false;
  // Evidence of the localised pose, and the map's in-map score of it (-1 without a trust
  // model in the map; scored also with TrustOptions::use_map_model off). Filled for poses
  // that passed the confidence rule.
  TrustEvidence trust;
  double trust_score = -1;
  int prior_demoted = 0;  // retrieved images the prior moved behind the others
  double score = 0;
  Difficulty difficulty = Difficulty::kHard;
  int k = 0;
  int k_star = 0;
  int pairs_matched = 0;
  bool escalated = false;  // k* pairs gave no (verified) pose; the rest of the top k were matched
  std::vector<int> retrieved;  // top-k image indices, best first
  std::vector<float> retrieved_similarities;
  int num_matches = 0;          // 2D-2D matches over the matched pairs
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
  StageTimes times;
};

// Matches of the query against one mapping image, kept for reuse (evaluation sweeps).
struct PairMatches {
  int image_idx = -1;
  std::vector<FeatureMatch> matches;
};

// How many of the ranked pairs a query used (RunMatchSchedule).
struct MatchSchedule {
  int pairs_used = 0;
  bool verified = false;  // early exit stopped on a verified pose
  bool escalated = false;
};

class Localiser {
 public:
  // The map must outlive the localiser. Throws std::invalid_argument on bad options or a
  // map without a usable retrieval model.
  Localiser(const Map& map, const LocaliserOptions& options);

  // False (with result->message) only for bad input: empty image, size not matching the
  // camera, bad camera. A query that ran but could not be localised returns true with
  // result->success = false and the reason in result->message.
  //
  // after_retrieval, when given, sees the result once retrieval and AIR's decision are in
  // (score, difficulty, k, k*, retrieved); returning false stops the query there, unlocalised
  // (e.g. the ROS node skips hard queries while the VIO is healthy).
  bool Localise(const cv::Mat& image, const Camera& camera, LocaliseResult* result,
                const std::function<bool(const LocaliseResult&)>& after_retrieval = nullptr) const;
  // The same with per-call overrides. False also for a negative override.
  bool Localise(const cv::Mat& image, const Camera& camera, const LocaliseOverrides& overrides,
                LocaliseResult* result,
                const std::function<bool(const LocaliseResult&)>& after_retrieval = nullptr) const;
  // The same from extracted query features (ExtractQuery's outputs, e.g. a mapping image's
  // stored ones): retrieval, AIR, matching, pose, trust. False with result->message for
  // bad overrides (an exclusion mask of the wrong size).
  bool LocaliseFeatures(
      const LocalFeatures& query, const Eigen::VectorXf& global, const Camera& camera,
      const LocaliseOverrides& overrides, LocaliseResult* result,
      const std::function<bool(const LocaliseResult&)>& after_retrieval = nullptr) const;

  // Stages, public so that evaluation can reuse intermediate results.
  bool ExtractQuery(const cv::Mat& image, LocalFeatures* features, Eigen::VectorXf* global,
                    std::string* error) const;
  std::vector<RetrievalHit> Retrieve(const Eigen::VectorXf& global) const;
  // Moves hits whose camera is far from the prior behind the rest (PriorRetrievalOptions),
  // keeping the order within each group; returns how many were moved.
  int RerankByPrior(const PosePrior& prior, std::vector<RetrievalHit>* hits) const;
  // Trust evidence of result's pose from the pairs it used, then the map's trust model
  // (score, rejection, covariance calibration) when it has one and it is enabled.
  void AssessTrust(const LocalFeatures& query, const Camera& camera,
                   const std::vector<PairMatches>& pairs, LocaliseResult* result) const;
  AirDecision Decide(const std::vector<RetrievalHit>& hits) const;
  AirDecision Decide(const std::vector<RetrievalHit>& hits, const AirOptions& air) const;
  void MatchPairs(const LocalFeatures& query, const std::vector<int>& image_ids,
                  std::vector<PairMatches>* pairs) const;
  // 2D-3D from the pairs (every distinct 3D id per query keypoint), PnP, refinement.
  void EstimatePose(const LocalFeatures& query, const Camera& camera,
                    const std::vector<PairMatches>& pairs, LocaliseResult* result) const;
  // Correspondences of one pair that reproject within the RANSAC threshold under
  // cam_from_world; *total gets the pair's correspondence count.
  int CountAgreeing(const LocalFeatures& query, const Camera& camera, const PairMatches& pair,
                    const Rigid3d& cam_from_world, int* total) const;
  // Guided matching (GuidedMatchingOptions) against the given images, then refinement on
  // the inliers among the pairs' and the guided correspondences. Needs result->success;
  // keeps the pose when refinement fails. Adds the search to result->times.matching_ms and
  // the refinement to result->times.pose_ms.
  void PolishPose(const LocalFeatures& query, const Camera& camera, const std::vector<int>& images,
                  const std::vector<PairMatches>& pairs, LocaliseResult* result) const;
  // Which of the ranked pairs a query uses: the k* of the decision; with early exit, matched
  // in batches in rank order until a verified pose exists; with escalation, on to k when the
  // pairs give no pose (or, with escalate_unverified, no verified one). match_first(n) must make
  // pairs [0, n) of the ranking available in *pairs (n only grows); pose_of_first(n) gives the pose
  // from pairs [0, n). Localise runs it on fresh matches, the evaluation sweep on cached ones, so
  // both follow one rule.
  MatchSchedule RunMatchSchedule(
      const LocalFeatures& query, const Camera& camera, const AirDecision& decision,
      const std::vector<PairMatches>& pairs, const std::function<void(int n)>& match_first,
      const std::function<const LocaliseResult&(int n)>& pose_of_first) const;

  const LocaliserOptions& options() const { return options_; }
  const Map& map() const { return map_; }
  // The AIR options in effect (calibrated thresholds applied when enabled and present).
  const AirOptions& effective_air() const { return air_; }

 private:
  const Map& map_;
  LocaliserOptions options_;
  AirOptions air_;
  std::unique_ptr<LocalFeatureExtractor> extractor_;
  std::unique_ptr<GlobalDescriptor> global_;
};

}  // namespace air_hloc
