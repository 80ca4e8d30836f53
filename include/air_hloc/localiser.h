// The AIR-HLoc pipeline for one query: features -> retrieval and AIR -> matching ->
// 2D-3D -> pose -> trust. No ROS here; the node, the CLIs and the evaluation sweep all run
// it through LocaliseFeatures, the one entry point.
//
// Thread safety: a Localiser is immutable after construction, and Localise and
// LocaliseFeatures are const and safe to call concurrently from several threads (the node's
// image thread and its service thread do), each call with its own result and QueryMatches.
// The map must not change while the localiser uses it.
//
// Errors: out-parameters named `error` must not be null; other out-parameters are
// documented where they may be.
#pragma once

#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "air_hloc/features/local_features.h"
#include "air_hloc/localise/correspondences.h"
#include "air_hloc/localise/match_schedule.h"
#include "air_hloc/localise/options.h"
#include "air_hloc/localise/result.h"
#include "air_hloc/map/map.h"
#include "air_hloc/retrieval/global_descriptor.h"
#include "air_hloc/retrieval/index.h"

namespace air_hloc {

class Localiser {
 public:
  // Sees the result once retrieval and AIR's decision are in (score, difficulty, k, k*,
  // retrieved); returning false stops the query there (kSkipped), e.g. the ROS node skips
  // hard queries while the VIO is healthy.
  using AfterRetrieval = std::function<bool(const LocaliseResult&)>;

  // The map must outlive the localiser. Throws std::invalid_argument on bad options, a
  // map without a usable retrieval model, or query backends that do not match the map's.
  Localiser(const Map& map, const LocaliserOptions& options);

  // False (status kBadInput, the reason in result->message) only for bad input: an empty
  // image, a size not matching the camera, a bad camera, bad overrides. A query that ran
  // but could not be localised returns true with status kNotLocalised and the reason in
  // result->message.
  bool Localise(const cv::Mat& image, const Camera& camera, LocaliseResult* result,
                const AfterRetrieval& after_retrieval = nullptr) const;
  bool Localise(const cv::Mat& image, const Camera& camera, const LocaliseOverrides& overrides,
                LocaliseResult* result, const AfterRetrieval& after_retrieval = nullptr) const;
  // The same from extracted query features (ExtractQuery's outputs, or a mapping image's
  // stored ones). matches (may be null: fresh ones) supplies the pairs and the poses from
  // them, and keeps what this call adds: a sweep passes one per query to many settings.
  bool LocaliseFeatures(const LocalFeatures& query, const Eigen::VectorXf& global,
                        const Camera& camera, const LocaliseOverrides& overrides,
                        LocaliseResult* result, const AfterRetrieval& after_retrieval = nullptr,
                        QueryMatches* matches = nullptr) const;

  // Stages, public for evaluation (sweeps, calibration) that reuses their results.
  bool ExtractQuery(const cv::Mat& image, LocalFeatures* features, Eigen::VectorXf* global,
                    std::string* error) const;
  // The global descriptor of features alone, without their image: VLAD's; false with
  // *error for a model that needs the image (ONNX).
  bool DescribeFeatures(const LocalFeatures& features, Eigen::VectorXf* global,
                        std::string* error) const;
  // Every map image, most similar first.
  std::vector<RetrievalHit> Retrieve(const Eigen::VectorXf& global) const;
  // Makes matches->pairs() hold the query's matches with ranked[0, n), matching in
  // parallel what is not kept already.
  void Match(const LocalFeatures& query, const std::vector<int>& ranked, int n,
             QueryMatches* matches) const;
  // The pose from the first n of matches->pairs() (n <= their number), estimated once.
  const PoseAttempt& EstimatePose(const LocalFeatures& query, const Camera& camera, int n,
                                  QueryMatches* matches) const;

  const LocaliserOptions& options() const { return options_; }
  const Map& map() const { return map_; }
  // The AIR options in effect (calibrated thresholds applied when enabled and present).
  const AirOptions& effective_air() const { return air_; }
  // The similarity a guided find needs to verify the predicted view (TrustOptions).
  double verify_min_similarity() const { return verify_min_similarity_; }

 private:
  // Stages of LocaliseFeatures.
  bool CheckInputs(const Camera& camera, const LocaliseOverrides& overrides,
                   LocaliseResult* result) const;
  // Fills the result's top k; *deeper gets the next ranks, up to escalation_depth * k.
  AirDecision RetrieveAndDecide(const Eigen::VectorXf& global, const LocaliseOverrides& overrides,
                                LocaliseResult* result, std::vector<int>* deeper,
                                std::vector<float>* deeper_similarities) const;
  int RerankByPrior(const PosePrior& prior, std::vector<RetrievalHit>* hits) const;
  void RunSchedule(const LocalFeatures& query, const Camera& camera, const AirDecision& decision,
                   const std::vector<int>& ranked, QueryMatches* matches,
                   LocaliseResult* result) const;
  void PolishPose(const LocalFeatures& query, const Camera& camera,
                  const std::vector<PairMatches>& pairs, LocaliseResult* result) const;
  void AddGuidedCorrespondences(const LocalFeatures& query, const Camera& camera,
                                const std::vector<int>& images, const Rigid3d& cam_from_world,
                                Correspondences* corr) const;
  void AssessTrust(const LocalFeatures& query, const Camera& camera,
                   const std::vector<PairMatches>& pairs, const PosePrior* prior,
                   LocaliseResult* result) const;
  // TrustOptions::prior_support's test of the calibrated pose; fills prior_mahalanobis2.
  bool PriorSupports(const PosePrior& prior, LocaliseResult* result) const;
  // The trust evidence of a pose on the pairs; false with *error for a bad camera.
  bool EvidenceOf(const LocalFeatures& query, const Camera& camera,
                  const std::vector<PairMatches>& pairs, const PoseEstimate& pose,
                  TrustEvidence* evidence, std::string* error) const;
  // The map's trust model in use, and its threshold; null when none.
  const TrustModel* TrustModelInUse(double* min_score) const;
  // The second pass of ReextractOptions over a query that *result did not localise.
  void Reextract(const cv::Mat& image, const Eigen::VectorXf& global, const Camera& camera,
                 const LocaliseOverrides& overrides, LocaliseResult* result) const;
  TrustInputs CollectTrustInputs(const LocalFeatures& query, const Camera& camera,
                                 const std::vector<PairMatches>& pairs,
                                 const Rigid3d& cam_from_world) const;

  const Map& map_;
  LocaliserOptions options_;
  AirOptions air_;
  double verify_min_similarity_ = 1;
  std::unique_ptr<LocalFeatureExtractor> extractor_;
  std::unique_ptr<LocalFeatureExtractor> large_extractor_;  // ReextractOptions; null when off
  std::unique_ptr<GlobalDescriptor> global_;
};

}  // namespace air_hloc
