#include "air_hloc/localiser.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <unordered_set>

#include "air_hloc/pose/absolute_pose.h"
#include "air_hloc/pose/pose_confidence.h"
#include "air_hloc/retrieval/vlad.h"
#include "air_hloc/util/parallel.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {

void EarlyExitOptions::Check() const {
  if (min_inliers < 4) throw std::invalid_argument("EarlyExitOptions: min_inliers must be >= 4");
  if (!(min_next_inlier_ratio >= 0 && min_next_inlier_ratio <= 1))
    throw std::invalid_argument("EarlyExitOptions: min_next_inlier_ratio must be in [0, 1]");
  if (min_next_agreeing < 0)
    throw std::invalid_argument("EarlyExitOptions: min_next_agreeing must be >= 0");
  if (!(min_confidence >= 0 && min_confidence <= 1))
    throw std::invalid_argument("EarlyExitOptions: min_confidence must be in [0, 1]");
}

void LocaliserOptions::Check() const {
  air.Check();
  matcher.Check();
  ransac.Check();
  refine.Check();
  early_exit.Check();
  if (min_inliers < 4) throw std::invalid_argument("LocaliserOptions: min_inliers must be >= 4");
  if (!(ambiguity_ratio >= 0 && ambiguity_ratio <= 1))
    throw std::invalid_argument("LocaliserOptions: ambiguity_ratio must be in [0, 1]");
  if (!(ambiguity_min_distance >= 0 && ambiguity_min_angle >= 0))
    throw std::invalid_argument("LocaliserOptions: ambiguity thresholds must be >= 0");
  if (!(distinct_similarity > -1 && distinct_similarity <= 1))
    throw std::invalid_argument("LocaliserOptions: distinct_similarity must be in (-1, 1]");
  if (!(min_distinct_support >= 0))
    throw std::invalid_argument("LocaliserOptions: min_distinct_support must be >= 0");
  if (num_threads < 0) throw std::invalid_argument("LocaliserOptions: num_threads must be >= 0");
}

Localiser::Localiser(const Map& map, const LocaliserOptions& options)
    : map_(map), options_(options), air_(options.air) {
  options_.Check();
  if (map_.images.empty()) throw std::invalid_argument("Localiser: the map has no images");
  if (map_.global_model != "vlad")
    throw std::invalid_argument("Localiser: unsupported global model '" + map_.global_model + "'");
  if (map_.vlad.centers.rows() == 0)
    throw std::invalid_argument("Localiser: the map has no VLAD codebook");
  if (map_.global_descriptors.rows() != map_.NumImages())
    throw std::invalid_argument("Localiser: the map's global descriptors do not match its images");
  if (options_.use_calibrated_thresholds && map_.calibrated.valid &&
      air_.mode == RetrievalMode::kAir) {
    air_.gamma_low = map_.calibrated.gamma_low;
    air_.gamma_high = map_.calibrated.gamma_high;
  }
  air_.Check();
  // Pairs are matched in parallel on our own threads; a multi-threaded BLAS under each
  // would oversubscribe the cores (the setting is process-wide).
  SetMatcherBlasThreads(1);
  extractor_ = std::make_unique<SiftExtractor>(map_.sift);
  global_ = std::make_unique<VladDescriptor>(map_.vlad);
}

bool Localiser::ExtractQuery(const cv::Mat& image, LocalFeatures* features, Eigen::VectorXf* global,
                             std::string* error) const {
  if (!extractor_->Extract(image, features, error)) return false;
  // Same rounding as the map's descriptors, so both sides of a match agree.
  QuantizeDescriptors(map_.sift.descriptor_precision, &features->descriptors);
  return global_->Compute(image, *features, global, error);
}

std::vector<RetrievalHit> Localiser::Retrieve(const Eigen::VectorXf& global) const {
  return RetrieveAll(map_.global_descriptors, global);
}

AirDecision Localiser::Decide(const std::vector<RetrievalHit>& hits) const {
  return Decide(hits, air_);
}

AirDecision Localiser::Decide(const std::vector<RetrievalHit>& hits, const AirOptions& air) const {
  std::vector<float> sims(hits.size());
  for (size_t i = 0; i < hits.size(); ++i) sims[i] = hits[i].similarity;
  return DecideK(air, sims);
}

void Localiser::MatchPairs(const LocalFeatures& query, const std::vector<int>& image_ids,
                           std::vector<PairMatches>* pairs) const {
  pairs->assign(image_ids.size(), PairMatches());
  ParallelFor(static_cast<int>(image_ids.size()), options_.num_threads, [&](int i) {
    PairMatches& pm = (*pairs)[i];
    pm.image_idx = image_ids[i];
    MatchDescriptors(options_.matcher, query.descriptors,
                     map_.images[image_ids[i]].features.descriptors, &pm.matches);
  });
}

namespace {

// 2D-3D correspondences: every distinct 3D id per query keypoint, as hloc does.
struct Correspondences {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<int> query_idx;
  std::unordered_set<uint64_t> seen;
};

void AddCorrespondences(const Map& map, const LocalFeatures& query, const PairMatches& pair,
                        Correspondences* corr) {
  const MapImage& image = map.images[pair.image_idx];
  for (const FeatureMatch& m : pair.matches) {
    const int64_t pid = image.point3d_ids[m.db_idx];
    if (pid == kNoPoint3D) continue;
    const uint64_t key = (static_cast<uint64_t>(m.query_idx) << 40) ^ static_cast<uint64_t>(pid);
    if (!corr->seen.insert(key).second) continue;
    corr->points2d.emplace_back(query.keypoints(m.query_idx, 0), query.keypoints(m.query_idx, 1));
    corr->points3d.push_back(map.points3d[pid].xyz);
    corr->query_idx.push_back(m.query_idx);
  }
}

}  // namespace

void Localiser::EstimatePose(const LocalFeatures& query, const Camera& camera,
                             const std::vector<PairMatches>& pairs, LocaliseResult* result) const {
  Correspondences corr;
  result->num_matches = 0;
  for (const PairMatches& pair : pairs) {
    result->num_matches += static_cast<int>(pair.matches.size());
    AddCorrespondences(map_, query, pair, &corr);
  }
  result->num_correspondences = static_cast<int>(corr.points2d.size());
  result->success = false;
  result->num_inliers = 0;
  result->runner_up_inliers = 0;
  result->distinct_support = 0;
  result->runner_up_support = 0;
  result->confidence = 0;
  if (result->num_correspondences < options_.min_inliers) {
    result->message =
        "too few 2D-3D correspondences (" + std::to_string(result->num_correspondences) + ")";
    return;
  }
  Rigid3d cam_from_world;
  std::vector<int> inliers;
  RansacStats stats;
  if (!EstimateAbsolutePose(options_.ransac, corr.points2d, corr.points3d, camera, &cam_from_world,
                            &inliers, &stats) ||
      static_cast<int>(inliers.size()) < options_.min_inliers) {
    result->num_inliers = static_cast<int>(inliers.size());
    result->message = "too few PnP inliers (" + std::to_string(inliers.size()) + " of " +
                      std::to_string(corr.points2d.size()) + ")";
    return;
  }
  result->num_inliers = static_cast<int>(inliers.size());
  if (options_.ambiguity_ratio > 0 || options_.min_distinct_support > 0) {
    // Repeated structure (tiled textures, the same picture twice) can give a wrong pose
    // as many inliers as the right one; judge poses by their distinctive support.
    PoseConfidenceOptions confidence_options;
    confidence_options.distinct_similarity = options_.distinct_similarity;
    confidence_options.min_distinct_support = options_.min_distinct_support;
    confidence_options.ambiguity_ratio = options_.ambiguity_ratio;
    confidence_options.ambiguity_min_distance = options_.ambiguity_min_distance;
    confidence_options.ambiguity_min_angle = options_.ambiguity_min_angle;
    confidence_options.min_inliers = options_.min_inliers;
    PoseConfidence confidence;
    std::string error;
    if (!AssessPoseConfidence(confidence_options, options_.ransac, query, corr.points2d,
                              corr.points3d, corr.query_idx, camera, cam_from_world, inliers,
                              &confidence, &error)) {
      result->message = error;
      return;
    }
    cam_from_world = confidence.cam_from_world;
    inliers = std::move(confidence.inliers);
    result->num_inliers = static_cast<int>(inliers.size());
    result->runner_up_inliers = confidence.runner_up_inliers;
    result->distinct_support = confidence.distinct_support;
    result->runner_up_support = confidence.runner_up_support;
    result->confidence = confidence.confidence;
    if (!confidence.confident) {
      result->cam_from_world = cam_from_world;
      result->message = "not confident: " + confidence.reason;
      return;
    }
  }
  std::vector<Eigen::Vector2d> in2d;
  std::vector<Eigen::Vector3d> in3d;
  in2d.reserve(inliers.size());
  in3d.reserve(inliers.size());
  for (int i : inliers) {
    in2d.push_back(corr.points2d[i]);
    in3d.push_back(corr.points3d[i]);
  }
  Matrix6d covariance = Matrix6d::Zero();
  PoseRefinementStats refine_stats;
  Rigid3d refined = cam_from_world;
  if (!RefinePose(options_.refine, in2d, in3d, camera, &refined, &covariance, &refine_stats)) {
    result->num_inliers = static_cast<int>(inliers.size());
    result->message = "pose refinement failed";
    return;
  }
  result->cam_from_world = refined;
  result->covariance = covariance;
  result->num_inliers = static_cast<int>(inliers.size());
  result->success = true;
  result->message.clear();
}

bool Localiser::Localise(const cv::Mat& image, const Camera& camera, LocaliseResult* result,
                         const std::function<bool(const LocaliseResult&)>& after_retrieval) const {
  *result = LocaliseResult();
  try {
    camera.Check();
  } catch (const std::invalid_argument& e) {
    result->message = std::string("bad camera: ") + e.what();
    return false;
  }
  if (image.empty()) {
    result->message = "empty image";
    return false;
  }
  if (image.cols != camera.width || image.rows != camera.height) {
    result->message = "image size " + std::to_string(image.cols) + "x" +
                      std::to_string(image.rows) + " does not match the camera's " +
                      std::to_string(camera.width) + "x" + std::to_string(camera.height);
    return false;
  }

  Timer timer;
  LocalFeatures query;
  Eigen::VectorXf global;
  std::string error;
  if (!ExtractQuery(image, &query, &global, &error)) {
    result->message = error;
    return false;
  }
  result->times.features_ms = timer.ElapsedMs();

  timer.Restart();
  const std::vector<RetrievalHit> hits = Retrieve(global);
  const AirDecision decision = Decide(hits);
  result->score = decision.score;
  result->difficulty = decision.difficulty;
  result->k = decision.k;
  result->k_star = decision.k_star;
  for (int i = 0; i < decision.k; ++i) {
    result->retrieved.push_back(hits[i].image_idx);
    result->retrieved_similarities.push_back(hits[i].similarity);
  }
  result->times.retrieval_ms = timer.ElapsedMs();
  if (after_retrieval && !after_retrieval(*result)) {
    result->message = "stopped after retrieval by the caller";
    return true;
  }

  if (query.size() < options_.min_inliers) {
    result->message = "too few query keypoints (" + std::to_string(query.size()) + ")";
    return true;
  }
  const std::vector<int> to_match(result->retrieved.begin(),
                                  result->retrieved.begin() + decision.k_star);
  const bool early_exit = options_.early_exit.enabled && air_.mode == RetrievalMode::kAir;
  if (!early_exit) {
    timer.Restart();
    std::vector<PairMatches> pairs;
    MatchPairs(query, to_match, &pairs);
    result->pairs_matched = static_cast<int>(pairs.size());
    result->times.matching_ms = timer.ElapsedMs();
    timer.Restart();
    EstimatePose(query, camera, pairs, result);
    result->times.pose_ms = timer.ElapsedMs();
    return true;
  }

  // Early exit: match in rank order, a batch of (thread count) images at a time. After each
  // batch, the pose from all but the newest image must have enough inliers and explain the
  // newest image's correspondences; then the pose from all matched images is final.
  const int batch = std::max(1, ResolveNumThreads(options_.num_threads));
  std::vector<PairMatches> pairs;
  size_t next = 0;
  while (next < to_match.size()) {
    const size_t end = std::min(to_match.size(), next + batch);
    timer.Restart();
    std::vector<PairMatches> matched;
    MatchPairs(query, std::vector<int>(to_match.begin() + next, to_match.begin() + end), &matched);
    result->times.matching_ms += timer.ElapsedMs();
    for (auto& pm : matched) pairs.push_back(std::move(pm));
    next = end;
    result->pairs_matched = static_cast<int>(pairs.size());
    if (pairs.size() < 2 || next == to_match.size()) continue;

    timer.Restart();
    const std::vector<PairMatches> earlier(pairs.begin(), pairs.end() - 1);
    LocaliseResult candidate;
    EstimatePose(query, camera, earlier, &candidate);
    bool verified = false;
    if (candidate.success && candidate.num_inliers >= options_.early_exit.min_inliers &&
        candidate.confidence >= options_.early_exit.min_confidence) {
      Correspondences newest;
      AddCorrespondences(map_, query, pairs.back(), &newest);
      int agree = 0;
      const double thr = options_.ransac.max_error;
      for (size_t j = 0; j < newest.points2d.size(); ++j) {
        const Eigen::Vector3d pc = candidate.cam_from_world * newest.points3d[j];
        if (pc.z() <= 0) continue;
        if ((camera.NormalizedToImage(pc.hnormalized()) - newest.points2d[j]).norm() < thr) ++agree;
      }
      verified = agree >= options_.early_exit.min_next_agreeing &&
                 agree >= options_.early_exit.min_next_inlier_ratio * newest.points2d.size();
    }
    result->times.pose_ms += timer.ElapsedMs();
    if (verified) break;
  }
  timer.Restart();
  EstimatePose(query, camera, pairs, result);
  result->times.pose_ms += timer.ElapsedMs();
  return true;
}

}  // namespace air_hloc
