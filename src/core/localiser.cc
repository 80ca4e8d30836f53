#include "air_hloc/localiser.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <unordered_set>

#include "air_hloc/geometry/pose_covariance.h"
#include "air_hloc/localise/pose_from_pairs.h"
#include "air_hloc/map/chance_similarity.h"
#include "air_hloc/pose/absolute_pose.h"
#include "air_hloc/util/parallel.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

std::vector<PairMatches> FirstPairs(const QueryMatches& matches, int n) {
  return std::vector<PairMatches>(matches.pairs().begin(), matches.pairs().begin() + n);
}

// The inliers of cam_from_world among the correspondences.
void ExplainedPoints(const Correspondences& corr, const Camera& camera,
                     const Rigid3d& cam_from_world, double max_error_px,
                     std::vector<Eigen::Vector2d>* in2d, std::vector<Eigen::Vector3d>* in3d) {
  for (int i : ExplainedCorrespondences(cam_from_world, corr.points2d, corr.points3d, camera,
                                        max_error_px)) {
    in2d->push_back(corr.points2d[i]);
    in3d->push_back(corr.points3d[i]);
  }
}

// Why the map's trust model refused a pose.
std::string UntrustedMessage(const LocaliseResult& r, double min_score, double min_verified_view) {
  char buf[256];
  if (r.trust_score < min_score) {
    std::snprintf(buf, sizeof(buf),
                  "not confident: in-map score %.3f < %.3f (%d inliers, %.0f %% off one plane, "
                  "%d supporting images): possibly a place outside the map",
                  r.trust_score, min_score, r.trust.inliers, 100 * r.trust.off_plane,
                  r.trust.supporting_images);
  } else {
    std::snprintf(buf, sizeof(buf),
                  "not confident: the map verifies %.0f %% of the predicted view, < %.0f %% "
                  "(in-map score %.3f): possibly a shared picture in a place outside the map",
                  100 * r.trust.verified_view, 100 * min_verified_view, r.trust_score);
  }
  return buf;
}

}  // namespace

const char* LocaliseStatusName(LocaliseStatus status) {
  switch (status) {
    case LocaliseStatus::kBadInput:
      return "bad_input";
    case LocaliseStatus::kSkipped:
      return "skipped";
    case LocaliseStatus::kNotLocalised:
      return "not_localised";
    case LocaliseStatus::kLocalised:
      return "localised";
  }
  return "unknown";
}

Localiser::Localiser(const Map& map, const LocaliserOptions& options)
    : map_(map), options_(options), air_(options.air) {
  options_.Check();
  if (map_.images.empty()) throw std::invalid_argument("Localiser: the map has no images");
  if (map_.global_descriptors.rows() != map_.NumImages())
    throw std::invalid_argument("Localiser: the map's global descriptors do not match its images");
  if (options_.use_calibrated_thresholds && map_.calibrated.valid &&
      air_.mode == RetrievalMode::kAir) {
    air_.gamma_low = map_.calibrated.gamma_low;
    air_.gamma_high = map_.calibrated.gamma_high;
  }
  air_.Check();
  verify_min_similarity_ = std::max(options_.guided.min_similarity,
                                    ChanceSimilarity(map_, options_.trust.verify_chance_rate));
  // Pairs are matched in parallel on our own threads; a multi-threaded BLAS under each
  // would oversubscribe the cores (the setting is process-wide).
  SetMatcherBlasThreads(1);
  // The map's own backends, so that query and map features are comparable.
  std::string error;
  if (!MakeLocalExtractor(map_, options_.backends, &extractor_, &error) ||
      !MakeGlobalDescriptor(map_, options_.backends, &global_, &error)) {
    throw std::invalid_argument("Localiser: " + error);
  }
  if (options_.reextract.enabled) {
    if (map_.backends.local.kind != "sift")
      throw std::invalid_argument("Localiser: re-extraction needs a map of SIFT features");
    SiftOptions sift = map_.sift;
    sift.max_keypoints = options_.reextract.max_keypoints;
    sift.contrast_threshold *= options_.reextract.contrast_scale;
    if (!MakeLocalExtractor(map_.backends.local, sift, options_.backends, &large_extractor_,
                            &error)) {
      throw std::invalid_argument("Localiser: " + error);
    }
  }
}

bool Localiser::ExtractQuery(const cv::Mat& image, LocalFeatures* features, Eigen::VectorXf* global,
                             std::string* error) const {
  if (!extractor_->Extract(image, features, error)) return false;
  // Same rounding as the map's descriptors, so both sides of a match agree.
  QuantizeDescriptors(map_.sift.descriptor_precision, &features->descriptors);
  return global_->Compute(image, *features, global, error);
}

bool Localiser::DescribeFeatures(const LocalFeatures& features, Eigen::VectorXf* global,
                                 std::string* error) const {
  return global_->Compute(cv::Mat(), features, global, error);
}

std::vector<RetrievalHit> Localiser::Retrieve(const Eigen::VectorXf& global) const {
  return RetrieveAll(map_.global_descriptors, global);
}

void Localiser::Match(const LocalFeatures& query, const std::vector<int>& ranked, int n,
                      QueryMatches* matches) const {
  n = std::min<int>(n, static_cast<int>(ranked.size()));
  std::vector<PairMatches>& pairs = matches->pairs_;
  // Kept pairs hold for this ranking only up to its first difference.
  size_t same = 0;
  while (same < pairs.size() && same < ranked.size() && pairs[same].image_idx == ranked[same])
    ++same;
  if (same < pairs.size()) {
    pairs.resize(same);
    matches->poses_.erase(matches->poses_.upper_bound(static_cast<int>(same)),
                          matches->poses_.end());
  }
  const int first = static_cast<int>(pairs.size());
  if (n <= first) return;
  pairs.resize(n);
  ParallelFor(n - first, options_.num_threads, [&](int i) {
    PairMatches& pm = pairs[first + i];
    pm.image_idx = ranked[first + i];
    DescriptorMatrix scratch;
    MatchDescriptors(options_.matcher, query.descriptors, map_.Descriptors(pm.image_idx, &scratch),
                     &pm.matches);
  });
}

const PoseAttempt& Localiser::EstimatePose(const LocalFeatures& query, const Camera& camera, int n,
                                           QueryMatches* matches) const {
  if (n < 0 || n > static_cast<int>(matches->pairs().size()))
    throw std::logic_error("Localiser::EstimatePose: pose of more pairs than were matched");
  auto it = matches->poses_.find(n);
  if (it != matches->poses_.end()) return it->second;
  PoseAttempt attempt;
  EstimatePoseFromPairs(options_, map_, query, camera, FirstPairs(*matches, n), &attempt);
  return matches->poses_.emplace(n, std::move(attempt)).first->second;
}

void Localiser::AddGuidedCorrespondences(const LocalFeatures& query, const Camera& camera,
                                         const std::vector<int>& images,
                                         const Rigid3d& cam_from_world,
                                         Correspondences* corr) const {
  const GuidedMatcher matcher(options_.guided, query, camera, cam_from_world);
  DescriptorMatrix scratch;
  // Covisible images share most points: each 3D point is searched for once, through its
  // observation in the best-ranked image.
  std::vector<uint8_t> tried(map_.points3d.size(), 0);
  for (int image_idx : images) {
    const ImageFeatureView view = map_.Features(image_idx);
    const DescriptorMatrix& desc = map_.Descriptors(image_idx, &scratch);
    for (int j = 0; j < view.size; ++j) {
      const int64_t pid = view.point3d_ids[j];
      if (pid < 0 || pid >= static_cast<int64_t>(tried.size()) || tried[pid]) continue;
      tried[pid] = 1;
      const int q = matcher.Match(map_.points3d[pid].xyz, desc, j);
      if (q >= 0) corr->Add(query, q, map_, pid);
    }
  }
}

void Localiser::PolishPose(const LocalFeatures& query, const Camera& camera,
                           const std::vector<PairMatches>& pairs, LocaliseResult* result) const {
  if (!result->localised() || query.size() == 0) return;
  Timer timer;
  Correspondences corr;
  for (const PairMatches& pair : pairs) AddCorrespondences(map_, query, pair, &corr);
  const int from_pairs = corr.size();
  const Rigid3d pose = result->pose.cam_from_world;
  AddGuidedCorrespondences(query, camera, result->retrieved, pose, &corr);
  result->times.matching_ms += timer.ElapsedMs();

  timer.Restart();
  // Inliers of the verified pose among all correspondences, then one refinement.
  std::vector<Eigen::Vector2d> in2d;
  std::vector<Eigen::Vector3d> in3d;
  ExplainedPoints(corr, camera, pose, options_.ransac.max_error, &in2d, &in3d);
  Rigid3d refined = pose;
  Matrix6d covariance = Matrix6d::Zero();
  PoseRefinementStats stats;
  const bool refine =
      static_cast<int>(in2d.size()) > result->pose.num_inliers &&
      RefinePose(options_.refine, in2d, in3d, camera, &refined, &covariance, &stats);
  result->times.pose_ms += timer.ElapsedMs();
  if (!refine) return;
  PoseEstimate& out = result->pose;
  out.cam_from_world = refined;
  out.covariance = covariance;
  out.covariance_valid = stats.covariance_valid;
  out.num_guided = corr.size() - from_pairs;
  out.num_correspondences = corr.size();
  out.num_inliers = static_cast<int>(in2d.size());
}

bool Localiser::Localise(const cv::Mat& image, const Camera& camera, LocaliseResult* result,
                         const AfterRetrieval& after_retrieval) const {
  return Localise(image, camera, LocaliseOverrides(), result, after_retrieval);
}

bool Localiser::Localise(const cv::Mat& image, const Camera& camera,
                         const LocaliseOverrides& overrides, LocaliseResult* result,
                         const AfterRetrieval& after_retrieval) const {
  *result = LocaliseResult();
  result->status = LocaliseStatus::kBadInput;
  std::string why;
  if (!camera.IsValid(&why)) {
    result->message = "bad camera: " + why;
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
  if (!ExtractQuery(image, &query, &global, &result->message)) return false;
  const double features_ms = timer.ElapsedMs();
  const bool ok = LocaliseFeatures(query, global, camera, overrides, result, after_retrieval);
  result->times.features_ms = features_ms;
  if (ok && result->status == LocaliseStatus::kNotLocalised && large_extractor_)
    Reextract(image, global, camera, overrides, result);
  return ok;
}

void Localiser::Reextract(const cv::Mat& image, const Eigen::VectorXf& global, const Camera& camera,
                          const LocaliseOverrides& overrides, LocaliseResult* result) const {
  Timer timer;
  LocalFeatures dense;
  std::string error;
  if (!large_extractor_->Extract(image, &dense, &error)) return;  // the first pass stands
  QuantizeDescriptors(map_.sift.descriptor_precision, &dense.descriptors);
  const double features_ms = timer.ElapsedMs();
  // The same retrieval: the global descriptor of the first extraction.
  LocaliseResult second;
  LocaliseFeatures(dense, global, camera, overrides, &second);
  second.reextracted = true;
  second.pairs_matched += result->pairs_matched;
  second.times.features_ms = result->times.features_ms + features_ms;
  second.times.retrieval_ms += result->times.retrieval_ms;
  second.times.matching_ms += result->times.matching_ms;
  second.times.pose_ms += result->times.pose_ms;
  *result = std::move(second);
}

int Localiser::RerankByPrior(const PosePrior& prior, std::vector<RetrievalHit>* hits) const {
  const PriorRetrievalOptions& o = options_.prior;
  // One sigma of each block: the square root of its largest variance, so that an uncertain
  // prior demotes less.
  const double sigma_rotation_deg =
      std::sqrt(std::max(0.0, prior.covariance.topLeftCorner<3, 3>().diagonal().maxCoeff())) *
      180.0 / M_PI;
  const double sigma_position_m =
      std::sqrt(std::max(0.0, prior.covariance.bottomRightCorner<3, 3>().diagonal().maxCoeff()));
  const double max_distance = o.max_distance_m + 3 * sigma_position_m;
  const double max_angle = std::min(180.0, o.max_angle_deg + 3 * sigma_rotation_deg);
  std::vector<RetrievalHit> near, far;
  for (const RetrievalHit& hit : *hits) {
    const bool close = SharesViewpoint(map_.images[hit.image_idx].cam_from_world,
                                       prior.cam_from_world, max_distance, max_angle);
    (close ? near : far).push_back(hit);
  }
  const int demoted = static_cast<int>(far.size());
  near.insert(near.end(), far.begin(), far.end());
  *hits = std::move(near);
  return demoted;
}

TrustInputs Localiser::CollectTrustInputs(const LocalFeatures& query, const Camera& camera,
                                          const std::vector<PairMatches>& pairs,
                                          const Rigid3d& cam_from_world) const {
  const double max_error = options_.ransac.max_error;
  // The pose's inliers among the pairs' correspondences, and each pair's share.
  Correspondences corr;
  TrustInputs inputs;
  for (const PairMatches& pair : pairs) {
    // Only the correspondences this pair adds: shared ones count for the first pair.
    const int before = corr.size();
    AddCorrespondences(map_, query, pair, &corr);
    std::vector<Eigen::Vector2d> p2(corr.points2d.begin() + before, corr.points2d.end());
    std::vector<Eigen::Vector3d> p3(corr.points3d.begin() + before, corr.points3d.end());
    int explained = 0;
    if (!p2.empty()) {
      explained = static_cast<int>(
          ExplainedCorrespondences(cam_from_world, p2, p3, camera, max_error).size());
    }
    inputs.image_inliers.push_back(explained);
  }
  std::unordered_set<int64_t> explained;
  for (int i :
       ExplainedCorrespondences(cam_from_world, corr.points2d, corr.points3d, camera, max_error)) {
    inputs.inlier_points2d.push_back(corr.points2d[i]);
    inputs.inlier_points3d.push_back(corr.points3d[i]);
    explained.insert(corr.point_ids[i]);
  }
  // What the matched images predict the query sees: their 3D points in front of the pose
  // and inside the image. A pose on a picture that also hangs elsewhere explains the
  // picture but not the surroundings these images show around it.
  // Those the inliers miss are searched for near their projection, as guided matching does.
  GuidedMatchingOptions verify = options_.guided;
  verify.min_similarity = verify_min_similarity_;
  const GuidedMatcher guided(verify, query, camera, cam_from_world);
  DescriptorMatrix scratch;
  std::unordered_set<int64_t> predicted;
  const Eigen::Vector3d query_centre = ProjectionCenter(cam_from_world);
  const bool limit_angle = options_.trust.predict_max_angle_deg < 180;
  const double min_cos = std::cos(options_.trust.predict_max_angle_deg * M_PI / 180.0);
  for (const PairMatches& pair : pairs) {
    const ImageFeatureView view = map_.Features(pair.image_idx);
    const Eigen::Vector3d image_centre =
        ProjectionCenter(map_.images[pair.image_idx].cam_from_world);
    const DescriptorMatrix* desc = nullptr;
    for (int j = 0; j < view.size; ++j) {
      const int64_t pid = view.point3d_ids[j];
      if (pid == kNoPoint3D || predicted.count(pid)) continue;
      const Eigen::Vector3d& xyz = map_.points3d[pid].xyz;
      const Eigen::Vector3d pc = cam_from_world * xyz;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d uv = camera.NormalizedToImage(pc.hnormalized());
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= camera.width || uv.y() >= camera.height) continue;
      const bool is_explained = explained.count(pid) > 0;
      if (limit_angle && !is_explained &&
          (xyz - query_centre).normalized().dot((xyz - image_centre).normalized()) < min_cos)
        continue;
      predicted.insert(pid);
      inputs.predicted_points2d.push_back(uv);
      inputs.explained_predicted += is_explained;
      if (!is_explained) {
        if (desc == nullptr) desc = &map_.Descriptors(pair.image_idx, &scratch);
        if (guided.Match(map_.points3d[pid].xyz, *desc, j) < 0) continue;
      }
      inputs.verified_points2d.push_back(uv);
    }
  }
  inputs.query_points2d.reserve(query.size());
  for (int i = 0; i < query.size(); ++i)
    inputs.query_points2d.push_back(query.keypoints.row(i).transpose().cast<double>());
  inputs.num_correspondences = corr.size();
  return inputs;
}

bool Localiser::EvidenceOf(const LocalFeatures& query, const Camera& camera,
                           const std::vector<PairMatches>& pairs, const PoseEstimate& pose,
                           TrustEvidence* evidence, std::string* error) const {
  TrustInputs inputs = CollectTrustInputs(query, camera, pairs, pose.cam_from_world);
  inputs.distinct_support = pose.distinct_support;
  inputs.confidence = pose.confidence;
  return ComputeTrustEvidence(inputs, camera, pose.cam_from_world, options_.trust.plane_tolerance_m,
                              evidence, error);
}

const TrustModel* Localiser::TrustModelInUse(double* min_score) const {
  if (!map_.trust.valid || !options_.trust.use_map_model) return nullptr;
  *min_score = options_.trust.min_score >= 0 ? options_.trust.min_score : map_.trust.min_score;
  return &map_.trust;
}

bool Localiser::PriorSupports(const PosePrior& prior, LocaliseResult* result) const {
  const TrustOptions& o = options_.trust;
  const PoseEstimate& pose = result->pose;
  result->prior_mahalanobis2 = PoseMahalanobis2(pose.cam_from_world.Inverse(),
                                                prior.cam_from_world.Inverse(), prior.covariance);
  // The largest eigenvalue bounds the region in every direction, correlations included.
  auto max_variance = [](const Eigen::Matrix3d& block) {
    return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(block, Eigen::EigenvaluesOnly)
        .eigenvalues()
        .maxCoeff();
  };
  const double max_variance_rotation = max_variance(prior.covariance.topLeftCorner<3, 3>());
  const double max_variance_position = max_variance(prior.covariance.bottomRightCorner<3, 3>());
  const double max_sigma_rad = o.prior_support_max_sigma_deg * M_PI / 180.0;
  return o.prior_support && pose.covariance_valid &&
         max_variance_rotation <= max_sigma_rad * max_sigma_rad &&
         max_variance_position <= o.prior_support_max_sigma_m * o.prior_support_max_sigma_m &&
         result->prior_mahalanobis2 <= o.prior_support_max_mahalanobis2;
}

void Localiser::AssessTrust(const LocalFeatures& query, const Camera& camera,
                            const std::vector<PairMatches>& pairs, const PosePrior* prior,
                            LocaliseResult* result) const {
  if (!result->localised()) return;
  if (!EvidenceOf(query, camera, pairs, result->pose, &result->trust, &result->message)) {
    result->status = LocaliseStatus::kNotLocalised;
    return;
  }
  // Scored also when the model is off, so that benchmarks can see the distributions.
  if (map_.trust.valid) result->trust_score = map_.trust.Score(result->trust);
  double min_score = 0;
  const TrustModel* model = TrustModelInUse(&min_score);
  if (model != nullptr && result->pose.covariance_valid)
    result->pose.covariance = model->CalibrateCovariance(result->pose.covariance);
  // The distance to the prior is reported with or without a model.
  const bool supported = prior != nullptr && PriorSupports(*prior, result);
  if (model == nullptr || model->Accepts(result->trust, min_score)) return;
  if (supported) {
    result->prior_supported = true;
    return;
  }
  result->status = LocaliseStatus::kNotLocalised;
  result->message = UntrustedMessage(*result, min_score, model->min_verified_view);
}

bool Localiser::CheckInputs(const Camera& camera, const LocaliseOverrides& overrides,
                            LocaliseResult* result) const {
  std::string why;
  if (overrides.k < 0) {
    result->message =
        "k override must be >= 0 (0: the configured k), got " + std::to_string(overrides.k);
  } else if (!camera.IsValid(&why)) {
    result->message = "bad camera: " + why;
  } else if (!overrides.excluded_images.empty() &&
             static_cast<int>(overrides.excluded_images.size()) != map_.NumImages()) {
    result->message = "exclusion mask has " + std::to_string(overrides.excluded_images.size()) +
                      " entries, the map " + std::to_string(map_.NumImages()) + " images";
  } else {
    return true;
  }
  result->status = LocaliseStatus::kBadInput;
  return false;
}

AirDecision Localiser::RetrieveAndDecide(const Eigen::VectorXf& global,
                                         const LocaliseOverrides& overrides, LocaliseResult* result,
                                         std::vector<int>* deeper,
                                         std::vector<float>* deeper_similarities) const {
  std::vector<RetrievalHit> hits = Retrieve(global);
  const std::vector<bool>& excluded = overrides.excluded_images;
  if (!excluded.empty()) {
    hits.erase(std::remove_if(hits.begin(), hits.end(),
                              [&](const RetrievalHit& h) { return excluded[h.image_idx]; }),
               hits.end());
  }
  if (overrides.prior && overrides.rerank_by_prior) {
    result->prior_used = true;
    result->prior_demoted = RerankByPrior(*overrides.prior, &hits);
  }
  // A copy of the few AIR numbers, not of the localiser: DecideK clamps k to the map.
  AirOptions air = air_;
  if (overrides.k > 0) air.k = overrides.k;
  const AirDecision decision = DecideK(air, Similarities(hits));
  result->score = decision.score;
  result->difficulty = decision.difficulty;
  result->k = decision.k;
  result->k_star = decision.k_star;
  for (int i = 0; i < decision.k; ++i) {
    result->retrieved.push_back(hits[i].image_idx);
    result->retrieved_similarities.push_back(hits[i].similarity);
  }
  // The ranks that an escalation beyond k may match.
  const size_t deepest = static_cast<size_t>(decision.k) * options_.escalation_depth;
  for (size_t i = decision.k; i < std::min(hits.size(), deepest); ++i) {
    deeper->push_back(hits[i].image_idx);
    deeper_similarities->push_back(hits[i].similarity);
  }
  return decision;
}

void Localiser::RunSchedule(const LocalFeatures& query, const Camera& camera,
                            const AirDecision& decision, const std::vector<int>& ranked,
                            QueryMatches* matches, LocaliseResult* result) const {
  Timer timer;
  ScheduleSteps steps;
  steps.num_ranked = static_cast<int>(ranked.size());
  steps.match_first = [&](int n) {
    timer.Restart();
    Match(query, ranked, n, matches);
    result->times.matching_ms += timer.ElapsedMs();
  };
  steps.pose_of_first = [&](int n) -> const PoseAttempt& {
    timer.Restart();
    const PoseAttempt& attempt = EstimatePose(query, camera, n, matches);
    result->times.pose_ms += timer.ElapsedMs();
    return attempt;
  };
  steps.count_agreeing = [&](int i, const Rigid3d& cam_from_world, int* total) {
    return CountAgreeing(map_, query, camera, matches->pairs()[i], cam_from_world,
                         options_.ransac.max_error, total);
  };
  // Before guided matching, which only adds support: a pose rejected here may still pass
  // after it, so this sends a query on rather than refusing it. Only the option asks.
  double min_score = 0;
  const TrustModel* model = options_.escalate_untrusted ? TrustModelInUse(&min_score) : nullptr;
  if (model != nullptr) {
    steps.trusted = [&, model, min_score](int n) {
      TrustEvidence evidence;
      std::string error;
      return EvidenceOf(query, camera, FirstPairs(*matches, n), steps.pose_of_first(n).pose,
                        &evidence, &error) &&
             model->Accepts(evidence, min_score);
    };
  }
  const MatchSchedule schedule = RunMatchSchedule(options_, air_.mode, decision, steps);
  result->pairs_matched = schedule.pairs_used;
  result->escalated = schedule.escalated;
  result->escalated_beyond_k = schedule.deeper;
  const PoseAttempt& attempt = steps.pose_of_first(schedule.pairs_used);
  result->pose = attempt.pose;
  result->message = attempt.message;
  result->status = attempt.success ? LocaliseStatus::kLocalised : LocaliseStatus::kNotLocalised;
}

bool Localiser::LocaliseFeatures(const LocalFeatures& query, const Eigen::VectorXf& global,
                                 const Camera& camera, const LocaliseOverrides& overrides,
                                 LocaliseResult* result, const AfterRetrieval& after_retrieval,
                                 QueryMatches* matches) const {
  *result = LocaliseResult();
  if (!CheckInputs(camera, overrides, result)) return false;
  Timer timer;
  std::vector<int> deeper;
  std::vector<float> deeper_similarities;
  const AirDecision decision =
      RetrieveAndDecide(global, overrides, result, &deeper, &deeper_similarities);
  result->times.retrieval_ms = timer.ElapsedMs();
  if (after_retrieval && !after_retrieval(*result)) {
    result->status = LocaliseStatus::kSkipped;
    result->message = "stopped after retrieval by the caller";
    return true;
  }
  if (query.size() < options_.confidence.min_inliers) {
    result->message = "too few query keypoints (" + std::to_string(query.size()) + ")";
    return true;
  }
  QueryMatches fresh;
  if (!matches) matches = &fresh;
  std::vector<int> ranked = result->retrieved;
  ranked.insert(ranked.end(), deeper.begin(), deeper.end());
  RunSchedule(query, camera, decision, ranked, matches, result);
  // What an escalation beyond k matched counts as retrieved (guided matching searches it).
  const int beyond_k = result->pairs_matched - decision.k;
  if (beyond_k > 0) {
    result->retrieved.assign(ranked.begin(), ranked.begin() + result->pairs_matched);
    result->retrieved_similarities.insert(result->retrieved_similarities.end(),
                                          deeper_similarities.begin(),
                                          deeper_similarities.begin() + beyond_k);
  }
  const std::vector<PairMatches> used = FirstPairs(*matches, result->pairs_matched);
  if (air_.mode == RetrievalMode::kAir && options_.guided.enabled) {
    PolishPose(query, camera, used, result);
  }
  timer.Restart();
  AssessTrust(query, camera, used, overrides.prior ? &*overrides.prior : nullptr, result);
  result->times.pose_ms += timer.ElapsedMs();
  return true;
}

}  // namespace air_hloc
