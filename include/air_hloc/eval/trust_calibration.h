// Fitting the map's TrustModel (pose/trust_model.h) from the map alone, without any query
// ground truth. Mapping images with known poses are localised as pseudo-queries through the
// query-time pipeline (Localiser::LocaliseFeatures):
// - held out: itself and its neighbourhood removed from retrieval (calibration.h's
//   ExcludedImages), so that it resembles an in-map query; a pose within
//   positive_max_* of its stored one is a positive;
// - place removed: every image that sees what it sees removed as well (ImagesSeeingPlace),
//   so that the map no longer holds its place, as for a query from another place; what it
//   still gets localised against is repeated or shared structure (a picture that hangs
//   twice).
// - composite: a piece of one mapping image (a random rectangle, the size of a picture on a
//   wall) inside the rest of another image from elsewhere, with that other place and the
//   piece's own neighbourhood removed from retrieval. It stands for a query from another
//   place that shows a poster, a shop front or a picture that also hangs in the map: the
//   pose it gets may be right for the piece but is wrong for the robot, so every localised
//   composite is a negative.
// - cropped: the features inside a random rectangle of one mapping image alone, held out as
//   above. It stands for an in-map query that sees part of what a mapping image saw (one
//   wall, a corner cut): harder positives than whole images, which keep every feature.
// - degraded: a mapping image itself, blurred or darkened (eval/image_degradation.h), its
//   features extracted afresh and localised held out as above. It stands for an in-map
//   query in motion or at dusk, which the stored features cannot imitate; it needs the
//   mapping images. It calibrates the covariance, and the in-map score only when
//   TrustCalibrationOptions::degraded_positives says so.
// - other view: held out as above, and every mapping image near it that looks the same
//   way removed too (ImagesSharingViewpoint), so that it is localised from farther away or
//   from other directions. It stands for an in-map query off the mapping path or driving it
//   the other way, whose evidence is weaker than a held-out image's: the mapping path
//   always has a neighbour that saw what a held-out image sees from about where it stood.
// Any other localised pose more than negative_min_* off is a negative, whichever kind it
// came from; poses in between are left out.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/eval/image_degradation.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map.h"
#include "air_hloc/pose/trust_model.h"

namespace air_hloc {

enum class PseudoQueryKind {
  kHeldOut = 0,
  kPlaceRemoved = 1,
  kComposite = 2,
  kCropped = 3,
  kDegraded = 4,
  kOtherView = 5
};

// The kind's name in the samples CSV ("held_out", "place_removed", ...).
const char* PseudoQueryKindName(PseudoQueryKind kind);

struct TrustSample {
  std::string name;
  PseudoQueryKind kind = PseudoQueryKind::kHeldOut;
  bool localised = false;  // passed the confidence rule (the poses the trust model judges)
  TrustEvidence evidence;
  double position_m = 0;
  double rotation_deg = 0;
  // The residual covariance (no trust model applied) and the error in its convention.
  Matrix6d covariance = Matrix6d::Zero();
  bool covariance_valid = false;
  Eigen::Matrix<double, 6, 1> error = Eigen::Matrix<double, 6, 1>::Zero();
};

struct TrustCalibrationOptions {
  // Positives: localised within these of the stored pose (the finest recall threshold).
  double positive_max_position_m = 0.25;
  double positive_max_rotation_deg = 2.0;
  // Negatives: localised at least this far off (either bound).
  double negative_min_position_m = 1.0;
  double negative_min_rotation_deg = 10.0;
  // L2 penalty on the standardised weights (not the bias) of the logistic regression;
  // each class carries total weight 1, so that the rarer negatives count as much.
  double ridge = 0.01;
  // min_score is set just above the highest score of the negatives that are wrong poses
  // once this fraction of them may pass (0: none), and never below floor_score.
  double max_false_accept = 0.0;
  double floor_score = 0.05;
  // Fewer than this many positives or negatives: no model (valid = false), as before.
  int min_positives = 20;
  int min_negatives = 5;
  // Covariance: after the maximum-likelihood scale and floors, everything is scaled up
  // until this fraction of the positives lies inside its chi2(6) ellipsoid of the same
  // probability.
  double coverage = 0.95;
  int min_covariance_samples = 20;
  // Composite pseudo-queries (above): off by default (on the shared datasets they stop
  // every out-of-map pose but cost 6-15 points of in-map recall: docs/benchmarks.md 12),
  // and the area of the piece, as a fraction of the image, drawn uniformly from [min, max].
  // min_score is raised above the composites only as far as it rejects at most max_positive_reject
  // of the positives: composites can look exactly like an in-map view of one picture, so no
  // threshold rejects them all.
  bool composites = false;
  double composite_min_area = 0.1;
  double composite_max_area = 0.35;
  double max_positive_reject = 0.01;
  // Cropped pseudo-queries (above), and the area of the crop as a fraction of the image.
  bool crops = false;
  double crop_min_area = 0.3;
  double crop_max_area = 0.7;
  // Degraded pseudo-queries (above; on when air_hloc_calibrate has the mapping images):
  // one per pseudo-query, motion blur and low light in turn. They always enter the
  // covariance fit. In the in-map score they count only with degraded_positives: their weak
  // evidence teaches the score to accept weak poses, and out-of-map poses are weak too (on
  // the shared and the validation scenes out-of-map publication rose by 1-3 points,
  // docs/benchmarks.md 12), so by default they make the covariance honest and leave the
  // rejection as it was.
  DegradationOptions degradation;
  bool degraded_positives = false;
  // TrustModel::min_verified_view: at most this fraction of the positives of every kind
  // (degraded ones included: they stand for the in-map queries whose view verifies least)
  // falls below it. Fixed before it was measured, as max_positive_reject.
  double max_view_reject = 0.01;
  // Other-view pseudo-queries (above; off by default: on the shared datasets they cost
  // 1.1 points of street's recall for no gain, docs/benchmarks.md 12): the images within
  // other_view_radius_m whose optical axes lie within other_view_max_angle_deg of the
  // pseudo-query's are removed. Both were fixed before they were measured: a robot a
  // corridor's width off its mapping path, or turned by more than half a camera's field of
  // view, sees what no nearby mapping image saw from its side.
  bool other_views = false;
  double other_view_radius_m = 2.0;
  double other_view_max_angle_deg = 45.0;

  void Check() const;  // Throws std::invalid_argument.
};

struct TrustCalibrationReport {
  int positives = 0;
  int negatives = 0;
  int left_out = 0;  // localised, neither positive nor negative
  // On the calibration samples, with the fitted model.
  double positives_rejected = 0;   // fraction
  double negatives_accepted = 0;   // fraction
  int composites = 0;              // of the negatives
  double composites_accepted = 0;  // fraction
  // The positives (of every kind) below min_verified_view, and the negatives it rejects
  // that the score alone accepts (fractions).
  double view_positives_rejected = 0;
  double view_negatives_rejected = 0;
  std::vector<double> positive_scores, negative_scores;
  // Covariance: fraction of positives inside their 95 % ellipsoid before (residual
  // covariance) and after calibration, and the samples used.
  int covariance_samples = 0;
  double coverage_before = 0;
  double coverage_after = 0;
  std::string reason;  // why no model (or no covariance calibration) was fitted, or empty
};

// Images that see the place image idx sees (itself included): those that share one of its
// 3D points, and those into whose view at least min_fraction of its 3D points project (in
// front of the camera, inside the image; occlusion is ignored, so this removes more rather
// than less). Shared 3D ids alone are not enough: depth-lifted points of one surface are
// not all merged into one track.
std::vector<bool> ImagesSeeingPlace(const Map& map, int idx, double min_fraction = 0.02);

// Images whose camera centre lies within radius_m of image idx's and whose optical axis
// lies within max_angle_deg of its own (itself included): the views of about its place
// from about its side.
std::vector<bool> ImagesSharingViewpoint(const Map& map, int idx, double radius_m,
                                         double max_angle_deg);

// Localises mapping image idx (stored features and global descriptor) with the excluded
// images left out of retrieval, and fills *sample against its stored pose. The localiser
// should use the query-time options with its trust model off. False with *error for a bad
// index or mask.
bool ObserveTrustSample(const Localiser& localiser, int idx, const std::vector<bool>& excluded,
                        PseudoQueryKind kind, TrustSample* sample, std::string* error);

// The composite of mapping image idx's features inside a rectangle of area_fraction of its
// image (aspect and place drawn from seed) and foreign_idx's features outside it; with
// foreign_idx < 0, the features inside the rectangle alone (a crop).
LocalFeatures MakeCompositeFeatures(const Map& map, int idx, int foreign_idx, double area_fraction,
                                    uint64_t seed);

// Localises that composite (its global descriptor from its features, so VLAD maps only)
// with the excluded images left out, and fills *sample (kind kComposite, or kCropped for
// foreign_idx < 0). False with
// *error for a bad index or mask, or a global model that needs images.
bool ObserveCompositeSample(const Localiser& localiser, int idx, int foreign_idx,
                            double area_fraction, uint64_t seed, const std::vector<bool>& excluded,
                            TrustSample* sample, std::string* error);

// Localises image (mapping image idx's pixels, degraded or not) through the query-time
// pipeline with the excluded images left out, and fills *sample (of kind) against idx's
// stored pose. False with *error for a bad index or mask, an empty image, or a localiser
// that cannot extract features.
bool ObserveImageSample(const Localiser& localiser, int idx, const cv::Mat& image,
                        const std::vector<bool>& excluded, PseudoQueryKind kind,
                        TrustSample* sample, std::string* error);

// Fits weights, bias and min_score (model->valid = true), or leaves the model invalid with
// report->reason when the samples are too few. False with *error on bad options.
bool FitTrustModel(const TrustCalibrationOptions& options, const std::vector<TrustSample>& samples,
                   TrustModel* model, TrustCalibrationReport* report, std::string* error);

// Fits covariance_scale and the floors on the positives with a valid covariance (leaves the
// model's covariance fields alone when too few). False with *error on bad options.
bool FitCovarianceCalibration(const TrustCalibrationOptions& options,
                              const std::vector<TrustSample>& samples, TrustModel* model,
                              TrustCalibrationReport* report, std::string* error);

// CSV: name,kind,localised,position_m,rotation_deg,<features...>,covariance_valid,nees.
// nees is against the residual covariance. Written atomically.
bool WriteTrustSamplesCsv(const std::string& path, const std::vector<TrustSample>& samples,
                          std::string* error);

}  // namespace air_hloc
