#include "air_hloc/localiser.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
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
  if (batch_size < 1) throw std::invalid_argument("EarlyExitOptions: batch_size must be >= 1");
}

void GuidedMatchingOptions::Check() const {
  if (!(radius_px > 0 && std::isfinite(radius_px)))
    throw std::invalid_argument("GuidedMatchingOptions: radius_px must be finite and > 0");
  if (!(ratio > 0 && ratio <= 1))
    throw std::invalid_argument("GuidedMatchingOptions: ratio must be in (0, 1]");
  if (!(min_similarity >= -1 && min_similarity <= 1))
    throw std::invalid_argument("GuidedMatchingOptions: min_similarity must be in [-1, 1]");
}

void TrustOptions::Check() const {
  if (!(min_score <= 1)) throw std::invalid_argument("TrustOptions: min_score must be <= 1");
  if (!(plane_tolerance_m >= 0))
    throw std::invalid_argument("TrustOptions: plane_tolerance_m must be >= 0");
}

void PriorRetrievalOptions::Check() const {
  if (!(max_distance_m >= 0))
    throw std::invalid_argument("PriorRetrievalOptions: max_distance_m must be >= 0");
  if (!(max_angle_deg >= 0 && max_angle_deg <= 180))
    throw std::invalid_argument("PriorRetrievalOptions: max_angle_deg must be in [0, 180]");
}

void LocaliserOptions::Check() const {
  air.Check();
  trust.Check();
  prior.Check();
  matcher.Check();
  ransac.Check();
  refine.Check();
  early_exit.Check();
  guided.Check();
  confidence.Check();
  if (num_threads < 0) throw std::invalid_argument("LocaliserOptions: num_threads must be >= 0");
  backends.Check();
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
  // Pairs are matched in parallel on our own threads; a multi-threaded BLAS under each
  // would oversubscribe the cores (the setting is process-wide).
  SetMatcherBlasThreads(1);
  // The map's own backends, so that query and map features are comparable.
  std::string error;
  if (!MakeLocalExtractor(map_, options_.backends, &extractor_, &error) ||
      !MakeGlobalDescriptor(map_, options_.backends, &global_, &error)) {
    throw std::invalid_argument("Localiser: " + error);
  }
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
    DescriptorMatrix scratch;
    MatchDescriptors(options_.matcher, query.descriptors, map_.Descriptors(image_ids[i], &scratch),
                     &pm.matches);
  });
}

namespace {

// 2D-3D correspondences: every distinct 3D id per query keypoint, as hloc does.
struct Correspondences {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<int> query_idx;
  std::vector<int64_t> point_ids;
  std::unordered_set<uint64_t> seen;
};

void AddCorrespondences(const Map& map, const LocalFeatures& query, const PairMatches& pair,
                        Correspondences* corr) {
  const ImageFeatureView image = map.Features(pair.image_idx);
  const int64_t num_points = static_cast<int64_t>(map.points3d.size());
  for (const FeatureMatch& m : pair.matches) {
    const int64_t pid = image.point3d_ids[m.db_idx];
    // Checked on every read: a mapped map's ids are validated at load, but the file
    // under a mapping can change afterwards (util/mapping_guard.h).
    if (pid < 0 || pid >= num_points) continue;
    const uint64_t key = (static_cast<uint64_t>(m.query_idx) << 40) ^ static_cast<uint64_t>(pid);
    if (!corr->seen.insert(key).second) continue;
    corr->points2d.emplace_back(query.keypoints(m.query_idx, 0), query.keypoints(m.query_idx, 1));
    corr->points3d.push_back(map.points3d[pid].xyz);
    corr->query_idx.push_back(m.query_idx);
    corr->point_ids.push_back(pid);
  }
}

// Query keypoints bucketed on a grid (CSR layout) whose cells are at least the search
// radius, so that a radius search visits the 3x3 cells around a point.
struct KeypointGrid {
  // Bounds the grid's memory whatever the radius and the image size.
  static constexpr double kMaxCells = 1 << 20;

  KeypointGrid(const LocalFeatures& query, const Camera& camera, double radius) {
    const double w = camera.width, h = camera.height;
    cell = std::max(radius, std::sqrt(w * h / kMaxCells));
    width = static_cast<int>(std::ceil(w / cell)) + 1;
    height = static_cast<int>(std::ceil(h / cell)) + 1;
    start.assign(static_cast<size_t>(width) * height + 1, 0);
    order.resize(query.size());
    std::vector<int> cell_idx(query.size(), -1);
    for (int i = 0; i < query.size(); ++i) {
      int cx, cy;
      if (CellOf(query.keypoints(i, 0), query.keypoints(i, 1), &cx, &cy)) {
        cell_idx[i] = cy * width + cx;
        ++start[cell_idx[i] + 1];
      }
    }
    for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int i = 0; i < query.size(); ++i) {
      if (cell_idx[i] >= 0) order[fill[cell_idx[i]]++] = i;
    }
  }

  // False for points off the grid, NaN included: the range is checked before the cast to
  // int, which is undefined for values an int cannot hold.
  bool CellOf(double x, double y, int* cx, int* cy) const {
    const double fx = std::floor(x / cell), fy = std::floor(y / cell);
    if (!(fx >= 0 && fx < width && fy >= 0 && fy < height)) return false;
    *cx = static_cast<int>(fx);
    *cy = static_cast<int>(fy);
    return true;
  }

  double cell = 1;
  int width = 0, height = 0;
  std::vector<int> start;  // keypoints of cell c: order[start[c]] .. order[start[c + 1] - 1]
  std::vector<int> order;
};

// A fresh result's message for an invalid camera.
bool CheckCamera(const Camera& camera, LocaliseResult* result) {
  try {
    camera.Check();
  } catch (const std::invalid_argument& e) {
    result->message = std::string("bad camera: ") + e.what();
    return false;
  }
  return true;
}

// The pose fields of a result, which EstimatePose fills.
void AssignPose(const LocaliseResult& from, LocaliseResult* to) {
  to->success = from.success;
  to->message = from.message;
  to->cam_from_world = from.cam_from_world;
  to->covariance = from.covariance;
  to->covariance_valid = from.covariance_valid;
  to->num_matches = from.num_matches;
  to->num_correspondences = from.num_correspondences;
  to->num_inliers = from.num_inliers;
  to->runner_up_inliers = from.runner_up_inliers;
  to->distinct_support = from.distinct_support;
  to->runner_up_support = from.runner_up_support;
  to->confidence = from.confidence;
}

}  // namespace

int Localiser::CountAgreeing(const LocalFeatures& query, const Camera& camera,
                             const PairMatches& pair, const Rigid3d& cam_from_world,
                             int* total) const {
  Correspondences corr;
  AddCorrespondences(map_, query, pair, &corr);
  const int agree =
      static_cast<int>(ExplainedCorrespondences(cam_from_world, corr.points2d, corr.points3d,
                                                camera, options_.ransac.max_error)
                           .size());
  if (total) *total = static_cast<int>(corr.points2d.size());
  return agree;
}

void Localiser::PolishPose(const LocalFeatures& query, const Camera& camera,
                           const std::vector<int>& images, const std::vector<PairMatches>& pairs,
                           LocaliseResult* result) const {
  if (!result->success || query.size() == 0) return;
  Timer timer;
  const GuidedMatchingOptions& g = options_.guided;
  Correspondences corr;
  for (const PairMatches& pair : pairs) AddCorrespondences(map_, query, pair, &corr);
  const size_t from_pairs = corr.points2d.size();

  const KeypointGrid grid(query, camera, g.radius_px);
  const Rigid3d& pose = result->cam_from_world;
  const double r2 = g.radius_px * g.radius_px;
  const float ratio2 = static_cast<float>(g.ratio * g.ratio);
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
      const Eigen::Vector3d pc = pose * map_.points3d[pid].xyz;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d uv = camera.NormalizedToImage(pc.hnormalized());
      int cx, cy;
      if (!grid.CellOf(uv.x(), uv.y(), &cx, &cy)) continue;
      int best = -1;
      float best_sim = -2, second_sim = -2;
      for (int y = std::max(0, cy - 1); y <= std::min(grid.height - 1, cy + 1); ++y) {
        for (int x = std::max(0, cx - 1); x <= std::min(grid.width - 1, cx + 1); ++x) {
          const int c = y * grid.width + x;
          for (int t = grid.start[c]; t < grid.start[c + 1]; ++t) {
            const int q = grid.order[t];
            const double dx = query.keypoints(q, 0) - uv.x(), dy = query.keypoints(q, 1) - uv.y();
            if (dx * dx + dy * dy > r2) continue;
            const float sim = query.descriptors.row(q).dot(desc.row(j));
            if (sim > best_sim) {
              second_sim = best_sim;
              best_sim = sim;
              best = q;
            } else if (sim > second_sim) {
              second_sim = sim;
            }
          }
        }
      }
      if (best < 0 || best_sim < g.min_similarity) continue;
      // Squared distances of unit vectors: 2 - 2 s.
      if (second_sim > -2 && (2 - 2 * best_sim) > ratio2 * (2 - 2 * second_sim)) continue;
      const uint64_t key = (static_cast<uint64_t>(best) << 40) ^ static_cast<uint64_t>(pid);
      if (!corr.seen.insert(key).second) continue;
      corr.points2d.emplace_back(query.keypoints(best, 0), query.keypoints(best, 1));
      corr.points3d.push_back(map_.points3d[pid].xyz);
      corr.query_idx.push_back(best);
      corr.point_ids.push_back(pid);
    }
  }

  result->times.matching_ms += timer.ElapsedMs();
  timer.Restart();
  // Inliers of the verified pose among all correspondences, then one refinement.
  std::vector<Eigen::Vector2d> in2d;
  std::vector<Eigen::Vector3d> in3d;
  for (int i : ExplainedCorrespondences(pose, corr.points2d, corr.points3d, camera,
                                        options_.ransac.max_error)) {
    in2d.push_back(corr.points2d[i]);
    in3d.push_back(corr.points3d[i]);
  }
  Rigid3d refined = pose;
  Matrix6d covariance = Matrix6d::Zero();
  PoseRefinementStats stats;
  const bool refine =
      static_cast<int>(in2d.size()) > result->num_inliers &&
      RefinePose(options_.refine, in2d, in3d, camera, &refined, &covariance, &stats);
  result->times.pose_ms += timer.ElapsedMs();
  if (!refine) return;
  result->cam_from_world = refined;
  result->covariance = covariance;
  result->covariance_valid = stats.covariance_valid;
  result->num_guided = static_cast<int>(corr.points2d.size() - from_pairs);
  result->num_correspondences = static_cast<int>(corr.points2d.size());
  result->num_inliers = static_cast<int>(in2d.size());
}

MatchSchedule Localiser::RunMatchSchedule(
    const LocalFeatures& query, const Camera& camera, const AirDecision& decision,
    const std::vector<PairMatches>& pairs, const std::function<void(int n)>& match_first,
    const std::function<const LocaliseResult&(int n)>& pose_of_first) const {
  MatchSchedule schedule;
  const bool air = air_.mode == RetrievalMode::kAir;
  const int k_star = decision.k_star;
  if (!(options_.early_exit.enabled && air)) {
    match_first(k_star);
    schedule.pairs_used = k_star;
  } else {
    // A batch of ee.batch_size images at a time. After each batch but the last, the pose
    // from all but the newest image must have enough inliers, be confident, and explain the
    // newest image's correspondences; then the pose from all matched images is final. A
    // query that needs all k* images is not verified: with escalate_unverified it goes on to
    // k (checking the last batch too was tried: 0.1 pairs fewer on gallery, but a repeated
    // picture then verified a pose 2 m off that k images correct).
    const EarlyExitOptions& ee = options_.early_exit;
    const int batch = ee.batch_size;
    int n = 0;
    while (n < k_star) {
      n = std::min(k_star, n + batch);
      match_first(n);
      if (n < 2 || n == k_star) continue;
      const LocaliseResult& candidate = pose_of_first(n - 1);
      if (!candidate.success || candidate.num_inliers < ee.min_inliers ||
          candidate.confidence < ee.min_confidence) {
        continue;
      }
      int total = 0;
      const int agree =
          CountAgreeing(query, camera, pairs[n - 1], candidate.cam_from_world, &total);
      if (agree >= ee.min_next_agreeing && agree >= ee.min_next_inlier_ratio * total) {
        schedule.verified = true;
        break;
      }
    }
    schedule.pairs_used = n;
  }
  const bool unverified =
      options_.early_exit.enabled && options_.escalate_unverified && !schedule.verified;
  if (air && decision.k > schedule.pairs_used &&
      ((options_.escalate_on_failure && !pose_of_first(schedule.pairs_used).success) ||
       unverified)) {
    match_first(decision.k);
    schedule.pairs_used = decision.k;
    schedule.escalated = true;
  }
  return schedule;
}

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
  result->covariance = Matrix6d::Zero();
  result->covariance_valid = false;
  if (result->num_correspondences < options_.confidence.min_inliers) {
    result->message =
        "too few 2D-3D correspondences (" + std::to_string(result->num_correspondences) + ")";
    return;
  }
  Rigid3d cam_from_world;
  std::vector<int> inliers;
  RansacStats stats;
  if (!EstimateAbsolutePose(options_.ransac, corr.points2d, corr.points3d, camera, &cam_from_world,
                            &inliers, &stats) ||
      static_cast<int>(inliers.size()) < options_.confidence.min_inliers) {
    result->num_inliers = static_cast<int>(inliers.size());
    result->message = "too few PnP inliers (" + std::to_string(inliers.size()) + " of " +
                      std::to_string(corr.points2d.size()) + ")";
    return;
  }
  result->num_inliers = static_cast<int>(inliers.size());
  if (options_.confidence.ambiguity_ratio > 0 || options_.confidence.min_distinct_support > 0) {
    // Repeated structure (tiled textures, the same picture twice) can give a wrong pose
    // as many inliers as the right one; judge poses by their distinctive support.
    PoseConfidence confidence;
    std::string error;
    if (!AssessPoseConfidence(options_.confidence, options_.ransac, query, corr.points2d,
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
  result->covariance_valid = refine_stats.covariance_valid;
  result->num_inliers = static_cast<int>(inliers.size());
  result->success = true;
  result->message.clear();
}

bool Localiser::Localise(const cv::Mat& image, const Camera& camera, LocaliseResult* result,
                         const std::function<bool(const LocaliseResult&)>& after_retrieval) const {
  return Localise(image, camera, LocaliseOverrides(), result, after_retrieval);
}

bool Localiser::Localise(const cv::Mat& image, const Camera& camera,
                         const LocaliseOverrides& overrides, LocaliseResult* result,
                         const std::function<bool(const LocaliseResult&)>& after_retrieval) const {
  *result = LocaliseResult();
  if (!CheckCamera(camera, result)) return false;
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
  const double features_ms = timer.ElapsedMs();
  const bool ok = LocaliseFeatures(query, global, camera, overrides, result, after_retrieval);
  result->times.features_ms = features_ms;
  return ok;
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
  const Eigen::Vector3d centre = ProjectionCenter(prior.cam_from_world);
  const Eigen::Vector3d axis = prior.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
  const double min_cos = std::cos(max_angle * M_PI / 180.0);
  std::vector<RetrievalHit> near, far;
  for (const RetrievalHit& hit : *hits) {
    const Rigid3d& image_from_world = map_.images[hit.image_idx].cam_from_world;
    const Eigen::Vector3d image_axis =
        image_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
    const bool close = (ProjectionCenter(image_from_world) - centre).norm() <= max_distance &&
                       image_axis.dot(axis) >= min_cos;
    (close ? near : far).push_back(hit);
  }
  const int demoted = static_cast<int>(far.size());
  near.insert(near.end(), far.begin(), far.end());
  *hits = std::move(near);
  return demoted;
}

void Localiser::AssessTrust(const LocalFeatures& query, const Camera& camera,
                            const std::vector<PairMatches>& pairs, LocaliseResult* result) const {
  if (!result->success) return;
  // The pose's inliers among the pairs' correspondences, and each pair's share.
  Correspondences corr;
  TrustInputs inputs;
  for (const PairMatches& pair : pairs) {
    const size_t before = corr.points2d.size();
    AddCorrespondences(map_, query, pair, &corr);
    std::vector<Eigen::Vector2d> p2(corr.points2d.begin() + before, corr.points2d.end());
    std::vector<Eigen::Vector3d> p3(corr.points3d.begin() + before, corr.points3d.end());
    int explained = 0;
    if (!p2.empty()) {
      explained = static_cast<int>(ExplainedCorrespondences(result->cam_from_world, p2, p3, camera,
                                                            options_.ransac.max_error)
                                       .size());
    }
    inputs.image_inliers.push_back(explained);
  }
  std::unordered_set<int64_t> explained;
  for (int i : ExplainedCorrespondences(result->cam_from_world, corr.points2d, corr.points3d,
                                        camera, options_.ransac.max_error)) {
    inputs.inlier_points2d.push_back(corr.points2d[i]);
    inputs.inlier_points3d.push_back(corr.points3d[i]);
    explained.insert(corr.point_ids[i]);
  }
  // What the matched images predict the query sees: their 3D points in front of the pose
  // and inside the image. A pose on a picture that also hangs elsewhere explains the
  // picture but not the surroundings these images show around it.
  std::unordered_set<int64_t> predicted;
  for (const PairMatches& pair : pairs) {
    const ImageFeatureView view = map_.Features(pair.image_idx);
    for (int j = 0; j < view.size; ++j) {
      const int64_t pid = view.point3d_ids[j];
      if (pid == kNoPoint3D || predicted.count(pid)) continue;
      const Eigen::Vector3d pc = result->cam_from_world * map_.points3d[pid].xyz;
      if (pc.z() <= 0) continue;
      const Eigen::Vector2d uv = camera.NormalizedToImage(pc.hnormalized());
      if (uv.x() < 0 || uv.y() < 0 || uv.x() >= camera.width || uv.y() >= camera.height) continue;
      predicted.insert(pid);
      inputs.explained_predicted += explained.count(pid) > 0;
    }
  }
  inputs.predicted_points = static_cast<int>(predicted.size());
  inputs.num_correspondences = static_cast<int>(corr.points2d.size());
  inputs.distinct_support = result->distinct_support;
  inputs.confidence = result->confidence;
  std::string error;
  if (!ComputeTrustEvidence(inputs, camera, result->cam_from_world,
                            options_.trust.plane_tolerance_m, &result->trust, &error)) {
    result->success = false;
    result->message = error;
    return;
  }
  const TrustModel& model = map_.trust;
  if (!model.valid) return;
  // Scored also when the model is off, so that benchmarks can see the distributions.
  result->trust_score = model.Score(result->trust);
  if (!options_.trust.use_map_model) return;
  if (result->covariance_valid) result->covariance = model.CalibrateCovariance(result->covariance);
  const double min_score =
      options_.trust.min_score >= 0 ? options_.trust.min_score : model.min_score;
  if (result->trust_score < min_score) {
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "not confident: in-map score %.3f < %.3f (%d inliers, %.0f %% off one plane, "
                  "%d supporting images): possibly a place outside the map",
                  result->trust_score, min_score, result->trust.inliers,
                  100 * result->trust.off_plane, result->trust.supporting_images);
    result->success = false;
    result->message = buf;
  }
}

bool Localiser::LocaliseFeatures(
    const LocalFeatures& query, const Eigen::VectorXf& global, const Camera& camera,
    const LocaliseOverrides& overrides, LocaliseResult* result,
    const std::function<bool(const LocaliseResult&)>& after_retrieval) const {
  *result = LocaliseResult();
  if (overrides.k < 0) {
    result->message =
        "k override must be >= 0 (0: the configured k), got " + std::to_string(overrides.k);
    return false;
  }
  // A copy of the few AIR numbers, not of the localiser: DecideK clamps k to the map.
  AirOptions air = air_;
  if (overrides.k > 0) air.k = overrides.k;
  if (!CheckCamera(camera, result)) return false;
  const std::vector<bool>& excluded = overrides.excluded_images;
  if (!excluded.empty() && static_cast<int>(excluded.size()) != map_.NumImages()) {
    result->message = "exclusion mask has " + std::to_string(excluded.size()) +
                      " entries, the map " + std::to_string(map_.NumImages()) + " images";
    return false;
  }
  Timer timer;
  std::vector<RetrievalHit> hits = Retrieve(global);
  if (!excluded.empty()) {
    hits.erase(std::remove_if(hits.begin(), hits.end(),
                              [&](const RetrievalHit& h) { return excluded[h.image_idx]; }),
               hits.end());
  }
  if (overrides.prior) result->prior_demoted = RerankByPrior(*overrides.prior, &hits);
  const AirDecision decision = Decide(hits, air);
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

  if (query.size() < options_.confidence.min_inliers) {
    result->message = "too few query keypoints (" + std::to_string(query.size()) + ")";
    return true;
  }
  // Matches and poses are made on demand by the schedule; poses are memoised by the
  // number of pairs they use, so the final pose is never estimated twice.
  std::vector<PairMatches> pairs;
  std::map<int, LocaliseResult> poses;
  auto match_first = [&](int n) {
    if (n <= static_cast<int>(pairs.size())) return;
    timer.Restart();
    std::vector<PairMatches> matched;
    MatchPairs(
        query,
        std::vector<int>(result->retrieved.begin() + pairs.size(), result->retrieved.begin() + n),
        &matched);
    for (auto& pm : matched) pairs.push_back(std::move(pm));
    result->times.matching_ms += timer.ElapsedMs();
  };
  auto pose_of_first = [&](int n) -> const LocaliseResult& {
    auto it = poses.find(n);
    if (it != poses.end()) return it->second;
    timer.Restart();
    LocaliseResult pose;
    EstimatePose(query, camera, std::vector<PairMatches>(pairs.begin(), pairs.begin() + n), &pose);
    result->times.pose_ms += timer.ElapsedMs();
    return poses.emplace(n, std::move(pose)).first->second;
  };
  const MatchSchedule schedule =
      RunMatchSchedule(query, camera, decision, pairs, match_first, pose_of_first);
  result->pairs_matched = schedule.pairs_used;
  result->escalated = schedule.escalated;
  AssignPose(pose_of_first(schedule.pairs_used), result);
  if (air_.mode == RetrievalMode::kAir && options_.guided.enabled && result->success) {
    PolishPose(query, camera, result->retrieved,
               std::vector<PairMatches>(pairs.begin(), pairs.begin() + schedule.pairs_used),
               result);
  }
  timer.Restart();
  AssessTrust(query, camera,
              std::vector<PairMatches>(pairs.begin(), pairs.begin() + schedule.pairs_used), result);
  result->times.pose_ms += timer.ElapsedMs();
  return true;
}

}  // namespace air_hloc
