// The options of the localiser (localiser.h), and the per-call overrides of one query.
#pragma once

#include <optional>
#include <vector>

#include "air_hloc/features/backend.h"
#include "air_hloc/features/guided_matching.h"
#include "air_hloc/features/matcher.h"
#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/pose/lo_ransac.h"
#include "air_hloc/pose/pose_confidence.h"
#include "air_hloc/pose/refine.h"
#include "air_hloc/retrieval/air.h"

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

// Covisibility clustering of the matched images (localise/covisibility.h), as hloc's
// localize_sfm does.
struct CovisibilityOptions {
  // A pose per cluster of covisible matched images, the best kept (off: one pose from all
  // pairs pooled).
  bool enabled = false;
  // Images sharing at least this many 3D points are covisible (hloc: 1).
  int min_shared_points = 1;

  void Check() const;  // Throws std::invalid_argument.
};

// A second extraction for queries that the map's keypoint budget does not localise (SIFT
// maps; beyond the paper): Localise extracts the query again with a larger budget and a
// lower contrast threshold and localises it once more against the same retrieval. Map
// images keep their stored features; only failing queries pay.
struct ReextractOptions {
  bool enabled = false;
  int max_keypoints = 8192;
  // The map's SIFT contrast threshold times this.
  double contrast_scale = 0.5;

  void Check() const;  // Throws std::invalid_argument.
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
  // A guided find counts for TrustEvidence::verified_view only if its similarity is at
  // least what this fraction of pairs of different 3D points of the map reaches by chance
  // (map/chance_similarity.h, measured when the localiser is made), and at least
  // guided.min_similarity. The guided floor alone is passed by chance: unit SIFT
  // descriptors of unrelated patches are often 0.7 alike.
  double verify_chance_rate = 0.01;
  // Below 180: a matched image's 3D point that the inliers miss is predicted (and searched
  // for) only when the query sees it within this angle of the image's viewing ray, since
  // SIFT-like descriptors rarely match across more than 30-40 degrees of viewpoint change.
  // Off by default: at 40 degrees correct poses far from the mapping path verified more of
  // their view, but so did poses on a shared picture, whose surroundings the map then
  // predicts from far off (out-of-map publication rose from 3 to 13 and from 0 to 12 of
  // 180 on the shared pair, docs/benchmarks.md 12). Calibrate again after changing it.
  double predict_max_angle_deg = 180.0;
  // A pose that the map's model rejects is still localised when the caller gives a tight
  // prior (LocaliseOverrides::prior: the VIO through the current correction) and the pose
  // agrees with it. Two independent sources then put the camera in the same place: the
  // map's geometry and the robot's own motion. Far from the mapping path correct poses
  // rest on too little of the map for the model, and wrong poses seldom land where the
  // robot already is. Without a prior (a lost robot, the CLI) nothing changes.
  bool prior_support = true;
  // Agreement: squared Mahalanobis distance of the pose from the prior, over the prior's
  // covariance alone, at most this (chi-square with 6 DoF at 99 %). The pose's own
  // covariance is left out: a weak pose is uncertain, and under the sum it would agree
  // with any prior; the pose must lie where the prior alone puts the camera.
  double prior_support_max_mahalanobis2 = 16.81;
  // Tight: the prior's largest position and rotation standard deviations at most these.
  // sqrt(16.81) = 4.1 sigmas then stay within 0.5 m and 5 deg, the bound beyond which the
  // benchmarks call a pose wrong, so agreement cannot vouch for a wrong pose.
  double prior_support_max_sigma_m = 0.12;
  double prior_support_max_sigma_deg = 1.2;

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
  // The VIO's prediction: re-ranks retrieval (PriorRetrievalOptions) when rerank_by_prior,
  // and may support a pose the trust model rejects (TrustOptions::prior_support).
  std::optional<PosePrior> prior;
  bool rerank_by_prior = true;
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
  // AIR with escalate_on_failure (beyond the paper): a query whose k images give no pose
  // goes on to 2k, then 3k, ... up to escalation_depth * k retrieved images (clamped to the
  // map's). 1: stop at k. Only such queries pay.
  int escalation_depth = 2;
  // ...and so does a query whose pose at k is weak: fewer than early_exit.min_inliers
  // inliers or a confidence below early_exit.min_confidence (with the confidence check off
  // every pose is weak, as for early exit). Far from the mapping path this recovers more,
  // at a cost on queries near it (docs/benchmarks.md §14).
  bool escalate_weak_beyond_k = false;
  // A pose that the map's trust model would reject counts as no pose for escalation, to k
  // and beyond k (only with a trust model in use). Far from the mapping path such poses
  // are often right but rest on too few images, and more images add support. Off: poses
  // on a picture that also hangs elsewhere gain support from more images too; with the
  // verified view it published no wrong in-map pose, but one more out-of-map pose on the
  // validation pair (2 of 120, over the 1 % target) and twice the pairs on a gallery far
  // from its mapping path (docs/benchmarks.md §14).
  bool escalate_untrusted = false;
  // Fewer RANSAC inliers than confidence.min_inliers: not localised. The confidence
  // against repeated structure (pose/pose_confidence.h) counts support in distinct
  // appearances, and a second pose from the correspondences the first leaves unexplained
  // competes with it; disabled when both confidence.ambiguity_ratio and
  // confidence.min_distinct_support are 0.
  PoseConfidenceOptions confidence;
  CovisibilityOptions covisibility;
  ReextractOptions reextract;
  TrustOptions trust;
  PriorRetrievalOptions prior;
  // Matching threads for the k* pairs; 0: hardware concurrency.
  int num_threads = 0;
  // Query-side model files for maps whose backends need them (features/backend.h).
  BackendOptions backends;

  void Check() const;  // Throws std::invalid_argument.
};

}  // namespace air_hloc
