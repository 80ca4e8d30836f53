// Whether a localised pose shows the place the map holds (beyond the repeated-structure
// confidence of pose_confidence.h), and how far its covariance can be believed.
//
// Places share pictures: a poster, a shop front or a sign that hangs in the map also hangs
// elsewhere. A query from elsewhere then gets a self-consistent pose with a hundred inliers,
// all on one flat picture, seen by one or two retrieved images. A pose of the mapped place
// rests on several structures at several depths, spread over the image, and agrees with
// several retrieved images. TrustEvidence measures this; TrustModel (fitted by
// air_hloc_calibrate from the map alone, stored in the map) turns it into an in-map score.
//
// The covariance from reprojection residuals only sees the noise of the inliers; map error
// and the correlation between neighbouring points are invisible to it. TrustModel holds a
// scale and a floor, fitted on held-out mapping images with known poses, that make it cover
// what was measured.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"
#include "air_hloc/geometry/rigid3.h"

namespace air_hloc {

using Matrix6d = Eigen::Matrix<double, 6, 6>;

// The evidence a pose rests on. Only inputs any query has are used: no ground truth.
struct TrustEvidence {
  int inliers = 0;
  double inlier_ratio = 0;     // inliers / 2D-3D correspondences
  double image_coverage = 0;   // fraction of a kGridCols x kGridRows image grid with an inlier
  double off_plane = 0;        // fraction of inliers off the dominant 3D plane of the inliers
  double depth_spread = 0;     // (p90 - p10) / median of the inliers' depths in the camera
  int supporting_images = 0;   // matched images with >= kMinImageSupport explained points
  double image_agreement = 0;  // supporting_images / matched images
  // Of the matched images' 3D points that project into the query under the pose, the
  // fraction the pose's inliers explain.
  double map_agreement = 0;
  // Of the grid cells where the matched images predict at least kMinCellPredicted of their
  // points, the fraction that hold an inlier. A pose on a picture that also hangs elsewhere
  // explains the picture's cells only: the map's surroundings of the picture land on other
  // things. Unlike map_agreement it does not fall with the match rate (night, blur), as long
  // as each part of the view keeps some inliers.
  double view_agreement = 0;
  // The same share over the predicted cells where the query has keypoints of its own
  // (kMinCellPredicted or more), with a cell reached also by a predicted point that a
  // guided search (features/guided_matching.h) finds near its projection. A surrounding
  // the matcher missed is not yet one that differs: its ratio test over the whole image
  // drops many true matches at night, under blur or on repeated texture, and a dark,
  // blurred or blank part of the query shows nothing either way. A query from another
  // place around a shared picture shows other things there, which the search, bounded by
  // the pose, does not find.
  double verified_view = 0;
  double distinct_support = 0;  // pose_confidence.h
  double confidence = 0;        // pose_confidence.h

  static constexpr int kGridCols = 8;
  static constexpr int kGridRows = 6;
  static constexpr int kMinImageSupport = 12;
  static constexpr int kMinCellPredicted = 3;
  // The model's inputs, in TrustModel::weights order (log of the counts).
  static constexpr int kNumFeatures = 11;
  Eigen::Matrix<double, kNumFeatures, 1> Features() const;
  static const char* FeatureName(int i);
};

// The inlier 3D points (world) and 2D points (px) of a pose; image_inliers[j] the number of
// the pose's explained correspondences of matched image j (may be empty).
struct TrustInputs {
  std::vector<Eigen::Vector2d> inlier_points2d;
  std::vector<Eigen::Vector3d> inlier_points3d;
  int num_correspondences = 0;
  std::vector<int> image_inliers;
  // The matched images' distinct 3D points inside the query's view under the pose (their
  // projections, px), and how many of them are among the inliers.
  std::vector<Eigen::Vector2d> predicted_points2d;
  int explained_predicted = 0;
  // The projections of the predicted points that the inliers explain or a guided search
  // finds (a subset of predicted_points2d), and the query's keypoints (px).
  std::vector<Eigen::Vector2d> verified_points2d;
  std::vector<Eigen::Vector2d> query_points2d;
  double distinct_support = 0;
  double confidence = 0;
};

// Fills *evidence. The plane fit is a deterministic RANSAC (fixed seed); a point is on the
// plane within max(plane_tolerance_m, 1 % of the median depth). False with *error when
// the camera is invalid or sizes differ.
bool ComputeTrustEvidence(const TrustInputs& inputs, const Camera& camera,
                          const Rigid3d& cam_from_world, double plane_tolerance_m,
                          TrustEvidence* evidence, std::string* error);

// Stored in the map (section TRST) by air_hloc_calibrate. Absent (valid = false) in maps
// from before it: then poses are judged by pose_confidence.h alone, and the covariance is
// the residual one, as before.
struct TrustModel {
  bool valid = false;
  // A stored model over another number of features (a map calibrated by another build) is
  // not applied: valid stays false and this holds its feature count (0: none such).
  int unusable_num_features = 0;
  // In-map score p = 1 / (1 + exp(-(bias + weights . (x - mean) / scale))), x =
  // TrustEvidence::Features(): logistic regression on the calibration's positives and
  // negatives. A pose with p < min_score is reported as not localised.
  Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1> mean =
      Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1>::Zero();
  Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1> scale =
      Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1>::Ones();
  Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1> weights =
      Eigen::Matrix<double, TrustEvidence::kNumFeatures, 1>::Zero();
  double bias = 0;
  double min_score = 0.5;
  // And a pose whose verified_view is below this is not localised either, whatever its
  // score: the calibration sets it so that a small share of its positives fall below
  // (TrustCalibrationOptions::max_view_reject). One linear score must also weigh the
  // repeated-structure evidence; out-of-map poses are those that the map's surroundings
  // of the picture do not verify, a question of this one feature.
  double min_verified_view = 0;
  // Covariance: covariance_scale * residual covariance + diag(rotation_floor_rad2 x 3,
  // position_floor_m2 x 3), in refine.h's convention. 0 / 1 / 0 keep the residual one.
  double covariance_scale = 1;
  double rotation_floor_rad2 = 0;
  double position_floor_m2 = 0;

  double Score(const TrustEvidence& evidence) const;
  // Score(evidence) >= min_score (min_score here, so that callers may override the
  // model's) and verified_view >= min_verified_view.
  bool Accepts(const TrustEvidence& evidence, double min_score) const;
  Matrix6d CalibrateCovariance(const Matrix6d& residual_covariance) const;
  // Finite values, positive scales; false with *error naming the field.
  bool Validate(std::string* error) const;
};

// Empty, or a warning for the log: the map holds a trust model this build cannot apply, so
// out-of-map poses are judged by pose_confidence.h alone until the map is recalibrated.
std::string UnusableTrustModelWarning(const TrustModel& model);

}  // namespace air_hloc
