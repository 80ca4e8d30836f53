// Trust evidence (spread, planes, supporting images) and the map's trust model.
#include "air_hloc/pose/trust_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "air_hloc/eval/metrics.h"
#include "air_hloc/eval/trust_calibration.h"

namespace air_hloc {
namespace {

Camera TestCamera() {
  Camera c;
  c.model = CameraModel::kPinhole;
  c.width = 640;
  c.height = 480;
  c.params = {500, 500, 319.5, 239.5};
  return c;
}

// Points seen by an identity camera: on the plane z = depth, or on two planes.
TrustInputs PlanarInputs(bool two_planes, int n) {
  const Camera camera = TestCamera();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  TrustInputs in;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector2d uv(u(rng) * 639, u(rng) * 479);
    const double depth = (two_planes && i % 2) ? 6.0 : 3.0;
    const Eigen::Vector2d xy = camera.ImageToNormalized(uv);
    in.inlier_points2d.push_back(uv);
    in.inlier_points3d.emplace_back(xy.x() * depth, xy.y() * depth, depth);
  }
  in.num_correspondences = 2 * n;
  return in;
}

TEST(TrustEvidence, APictureIsOnePlaneAndTwoWallsAreNot) {
  TrustEvidence flat, deep;
  std::string error;
  ASSERT_TRUE(
      ComputeTrustEvidence(PlanarInputs(false, 200), TestCamera(), Rigid3d(), 0.02, &flat, &error))
      << error;
  ASSERT_TRUE(
      ComputeTrustEvidence(PlanarInputs(true, 200), TestCamera(), Rigid3d(), 0.02, &deep, &error))
      << error;
  EXPECT_LT(flat.off_plane, 0.02);
  EXPECT_NEAR(flat.depth_spread, 0.0, 1e-9);
  EXPECT_GT(deep.off_plane, 0.4);
  EXPECT_GT(deep.depth_spread, 0.4);  // (6 - 3) / 6
  EXPECT_EQ(flat.inliers, 200);
  EXPECT_DOUBLE_EQ(flat.inlier_ratio, 0.5);
  // 200 random points cover nearly every one of the 48 cells.
  EXPECT_GT(flat.image_coverage, 0.9);
}

TEST(TrustEvidence, CoverageAndSupportingImagesCount) {
  TrustInputs in;
  // Two points in the top-left cell, one in the bottom-right.
  in.inlier_points2d = {{5, 5}, {10, 10}, {635, 475}};
  in.inlier_points3d = {{0, 0, 2}, {0.1, 0, 2}, {0, 0.1, 2}};
  in.num_correspondences = 3;
  in.image_inliers = {30, 11, 12, 0};
  in.predicted_points2d.assign(10, Eigen::Vector2d(5, 5));
  in.explained_predicted = 4;
  TrustEvidence ev;
  std::string error;
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.image_coverage, 2.0 / 48);
  EXPECT_EQ(ev.supporting_images, 2);
  EXPECT_DOUBLE_EQ(ev.image_agreement, 0.5);
  EXPECT_DOUBLE_EQ(ev.map_agreement, 0.4);
  // The only cell the map predicts holds an inlier.
  EXPECT_DOUBLE_EQ(ev.view_agreement, 1.0);
}

TEST(TrustEvidence, ViewAgreementIsTheShareOfPredictedCellsThatTheInliersReach) {
  // 80 x 80 px cells on a 640 x 480 image. The inliers lie on one picture (the top-left
  // cell); the map predicts points in four cells, one of them with too few to count.
  TrustInputs in;
  in.inlier_points2d = {{10, 10}, {20, 30}, {60, 70}};
  in.inlier_points3d = {{0, 0, 2}, {0.1, 0, 2}, {0, 0.1, 2}};
  in.num_correspondences = 3;
  for (const Eigen::Vector2d cell_corner : {Eigen::Vector2d(0, 0), Eigen::Vector2d(400, 0),
                                            Eigen::Vector2d(0, 400), Eigen::Vector2d(560, 400)}) {
    const int n = cell_corner.x() == 560 ? 2 : 5;  // the last cell: below kMinCellPredicted
    for (int i = 0; i < n; ++i)
      in.predicted_points2d.push_back(cell_corner + Eigen::Vector2d(10 + i, 10));
  }
  // A projection outside the image (or NaN) counts nowhere.
  in.predicted_points2d.push_back({-1, 5});
  in.predicted_points2d.push_back({std::nan(""), 5});
  TrustEvidence ev;
  std::string error;
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.view_agreement, 1.0 / 3);
  // Inliers in the other predicted cells too: the pose explains the whole predicted view.
  in.inlier_points2d.push_back({410, 20});
  in.inlier_points2d.push_back({15, 415});
  in.inlier_points3d.resize(5, Eigen::Vector3d(0, 0.2, 2));
  in.num_correspondences = 5;
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.view_agreement, 1.0);
  // Nothing predicted: no evidence either way.
  in.predicted_points2d.clear();
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.view_agreement, 0.0);
}

TEST(TrustEvidence, VerifiedViewCountsGuidedFindsWhereTheQueryShowsSomething) {
  // 80 x 80 px cells. The map predicts points in four cells (and two, too few to count, in
  // a fifth); the query has keypoints in three of the four. The inliers reach one of them,
  // a guided find a second; the predicted cell without keypoints is left out.
  TrustInputs in;
  in.inlier_points2d = {{10, 10}, {20, 30}, {60, 70}};
  in.inlier_points3d = {{0, 0, 2}, {0.1, 0, 2}, {0, 0.1, 2}};
  in.num_correspondences = 3;
  const std::vector<Eigen::Vector2d> corners = {{0, 0}, {400, 0}, {0, 400}, {240, 240}, {560, 400}};
  for (const Eigen::Vector2d& corner : corners) {
    const int n = corner.x() == 560 ? 2 : 5;
    for (int i = 0; i < n; ++i)
      in.predicted_points2d.push_back(corner + Eigen::Vector2d(10 + i, 10));
  }
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < 3; ++i)
      in.query_points2d.push_back(corners[c] + Eigen::Vector2d(30, 30 + i));
  in.verified_points2d = {{410, 10}, {250, 250}, {570, 410}};
  TrustEvidence ev;
  std::string error;
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.view_agreement, 1.0 / 4);
  EXPECT_DOUBLE_EQ(ev.verified_view, 2.0 / 3);
  // A cell with fewer than kMinCellPredicted keypoints shows nothing either way.
  in.query_points2d.pop_back();
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.verified_view, 2.0 / 2);
  // It is a model input of its own.
  EXPECT_DOUBLE_EQ(ev.Features()(TrustEvidence::kNumFeatures - 1), 1.0);
  EXPECT_STREQ(TrustEvidence::FeatureName(TrustEvidence::kNumFeatures - 1), "verified_view");
  // No keypoints in any predicted cell: no evidence either way.
  in.query_points2d.clear();
  ASSERT_TRUE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error)) << error;
  EXPECT_DOUBLE_EQ(ev.verified_view, 0.0);
}

TEST(TrustEvidence, BadInputIsAnError) {
  TrustInputs in = PlanarInputs(false, 10);
  in.inlier_points3d.pop_back();
  TrustEvidence ev;
  std::string error;
  EXPECT_FALSE(ComputeTrustEvidence(in, TestCamera(), Rigid3d(), 0.02, &ev, &error));
  EXPECT_NE(error.find("differ"), std::string::npos) << error;
  Camera bad = TestCamera();
  bad.width = 0;
  EXPECT_FALSE(ComputeTrustEvidence(PlanarInputs(false, 10), bad, Rigid3d(), 0.02, &ev, &error));
  EXPECT_NE(error.find("camera"), std::string::npos) << error;
}

TEST(TrustModel, ScoreRisesWithPositiveWeightsAndCovarianceGetsItsFloor) {
  TrustModel m;
  m.valid = true;
  m.weights(0) = 2.0;  // log inliers
  m.mean(0) = std::log1p(100.0);
  TrustEvidence few, many;
  few.inliers = 50;
  many.inliers = 500;
  EXPECT_LT(m.Score(few), 0.5);
  EXPECT_GT(m.Score(many), 0.5);
  TrustEvidence at_mean;
  at_mean.inliers = 100;
  EXPECT_NEAR(m.Score(at_mean), 0.5, 1e-12);

  m.covariance_scale = 4;
  m.rotation_floor_rad2 = 1e-6;
  m.position_floor_m2 = 1e-4;
  const Matrix6d c = m.CalibrateCovariance(Matrix6d::Identity() * 1e-8);
  EXPECT_NEAR(c(0, 0), 4e-8 + 1e-6, 1e-15);
  EXPECT_NEAR(c(5, 5), 4e-8 + 1e-4, 1e-15);
  EXPECT_EQ(c(0, 1), 0);
  // A zero residual covariance still gives a positive-definite one.
  const Matrix6d z = m.CalibrateCovariance(Matrix6d::Zero());
  EXPECT_GT(z.ldlt().vectorD().minCoeff(), 0);
}

TEST(TrustModel, ValidateNamesTheBadField) {
  TrustModel m;
  std::string error;
  EXPECT_TRUE(m.Validate(&error)) << error;
  m.scale(3) = 0;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("scale"), std::string::npos);
  m = TrustModel();
  m.position_floor_m2 = -1;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("floor"), std::string::npos);
  m = TrustModel();
  m.bias = std::nan("");
  EXPECT_FALSE(m.Validate(&error));
  m = TrustModel();
  m.min_verified_view = 1.5;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("min_verified_view"), std::string::npos);
}

TEST(TrustModel, AcceptsNeedsTheScoreAndTheVerifiedView) {
  TrustModel m;
  m.valid = true;  // all-zero weights: every pose scores 0.5
  m.min_verified_view = 0.4;
  TrustEvidence verified, unverified;
  verified.verified_view = 0.4;
  unverified.verified_view = 0.39;
  EXPECT_TRUE(m.Accepts(verified, 0.5));
  EXPECT_FALSE(m.Accepts(verified, 0.6));
  EXPECT_FALSE(m.Accepts(unverified, 0.5));
}

// Positives with many inliers spread off one plane, negatives with few on one picture.
std::vector<TrustSample> SyntheticSamples(int positives, int negatives, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  std::vector<TrustSample> samples;
  for (int i = 0; i < positives + negatives; ++i) {
    const bool in_map = i < positives;
    TrustSample s;
    s.localised = true;
    s.evidence.inliers = static_cast<int>(in_map ? 600 + 100 * n(rng) : 110 + 20 * n(rng));
    s.evidence.off_plane = std::clamp(in_map ? 0.5 + 0.1 * n(rng) : 0.05 + 0.03 * n(rng), 0.0, 1.0);
    s.evidence.image_coverage = in_map ? 0.7 : 0.3;
    s.evidence.supporting_images = in_map ? 3 : 1;
    s.position_m = in_map ? 0.01 : 3.0;
    s.rotation_deg = in_map ? 0.1 : 40;
    samples.push_back(s);
  }
  return samples;
}

TEST(TrustCalibration, SeparatesPositivesFromNegativesWithAThresholdAboveEveryNegative) {
  const std::vector<TrustSample> train = SyntheticSamples(200, 60, 1);
  TrustCalibrationOptions options;
  TrustModel model;
  TrustCalibrationReport report;
  std::string error;
  ASSERT_TRUE(FitTrustModel(options, train, &model, &report, &error)) << error;
  EXPECT_TRUE(model.valid);
  EXPECT_EQ(report.positives, 200);
  EXPECT_EQ(report.negatives, 60);
  EXPECT_EQ(report.negatives_accepted, 0.0);
  EXPECT_LT(report.positives_rejected, 0.02);
  for (double p : report.negative_scores) EXPECT_LT(p, model.min_score);
  // Held-out samples of the same kind are told apart too.
  int wrong = 0;
  for (const TrustSample& s : SyntheticSamples(100, 100, 2))
    wrong += (model.Score(s.evidence) >= model.min_score) != (s.position_m < 1);
  EXPECT_LE(wrong, 2);
}

// The report of FitTrustModel on samples (a failure is a test failure).
TrustCalibrationReport FitReport(const TrustCalibrationOptions& options,
                                 const std::vector<TrustSample>& samples, TrustModel* model) {
  TrustCalibrationReport report;
  std::string error;
  EXPECT_TRUE(FitTrustModel(options, samples, model, &report, &error)) << error;
  return report;
}

TEST(TrustCalibration, LocalisedCompositesAreNegativesAtAnyError) {
  std::vector<TrustSample> samples = SyntheticSamples(100, 10, 4);
  TrustSample composite = samples.front();  // an in-map-looking, accurate pose
  composite.kind = PseudoQueryKind::kComposite;
  samples.push_back(composite);
  composite.localised = false;  // not localised: no sample at all
  samples.push_back(composite);
  TrustCalibrationOptions options;
  TrustModel model;
  TrustCalibrationReport report = FitReport(options, samples, &model);
  EXPECT_EQ(report.positives, 100);
  EXPECT_EQ(report.negatives, 11);
  std::string error;
  options.composite_min_area = 0.5;
  options.composite_max_area = 0.4;
  EXPECT_FALSE(FitTrustModel(options, samples, &model, &report, &error));
  EXPECT_NE(error.find("composite"), std::string::npos) << error;
}

TEST(TrustCalibration, DegradedSamplesCountInTheScoreOnlyWhenAsked) {
  std::vector<TrustSample> samples = SyntheticSamples(100, 10, 6);
  for (TrustSample& s : samples) {
    s.covariance_valid = true;
    s.covariance = Matrix6d::Identity() * 1e-4;
  }
  TrustSample degraded = samples.front();  // an accurate pose, with fewer inliers
  degraded.kind = PseudoQueryKind::kDegraded;
  degraded.evidence.inliers = 150;
  for (int i = 0; i < 30; ++i) samples.push_back(degraded);
  TrustCalibrationOptions options;
  TrustModel model;
  EXPECT_EQ(FitReport(options, samples, &model).positives, 100);
  const TrustModel without = model;
  options.degraded_positives = true;
  EXPECT_EQ(FitReport(options, samples, &model).positives, 130);
  EXPECT_NE(model.weights, without.weights);
  // The covariance fit takes them either way.
  options.degraded_positives = false;
  TrustCalibrationReport report;
  std::string error;
  ASSERT_TRUE(FitCovarianceCalibration(options, samples, &model, &report, &error)) << error;
  EXPECT_EQ(report.covariance_samples, 130);
}

TEST(TrustCalibration, TheVerifiedViewFloorLeavesTheAllowedShareOfPositivesBelowIt) {
  // 200 positives of verified views 0.005 .. 1.0 and 20 degraded ones that verify less; the
  // negatives verify little, but their score already rejects them.
  std::vector<TrustSample> samples = SyntheticSamples(200, 20, 8);
  for (int i = 0; i < 200; ++i) samples[i].evidence.verified_view = (i + 1) / 200.0;
  for (int i = 200; i < 220; ++i) samples[i].evidence.verified_view = 0.1;
  TrustSample degraded = samples[199];
  degraded.kind = PseudoQueryKind::kDegraded;
  degraded.evidence.verified_view = 0.001;
  for (int i = 0; i < 20; ++i) samples.push_back(degraded);
  TrustCalibrationOptions options;
  options.max_view_reject = 0.05;
  TrustModel model;
  TrustCalibrationReport report = FitReport(options, samples, &model);
  // Degraded samples count here although they are not positives of the score. 11 of the
  // 220 may fall below the floor, fewer than the 20 degraded ones: the floor is theirs.
  EXPECT_EQ(report.positives, 200);
  EXPECT_DOUBLE_EQ(model.min_verified_view, 0.001);
  EXPECT_DOUBLE_EQ(report.view_positives_rejected, 0.0);
  options.max_view_reject = 0.25;  // 55 of 220: the 20 degraded and 35 of the others
  report = FitReport(options, samples, &model);
  EXPECT_DOUBLE_EQ(model.min_verified_view, 36 / 200.0);
  EXPECT_NEAR(report.view_positives_rejected, 55 / 220.0, 1e-12);
  EXPECT_NEAR(report.positives_rejected, 35 / 200.0, 0.02);
  options.max_view_reject = 1.0;
  std::string error;
  EXPECT_FALSE(FitTrustModel(options, samples, &model, &report, &error));
  EXPECT_NE(error.find("max_view_reject"), std::string::npos) << error;
}

TEST(TrustCalibration, TooFewNegativesGivesAScoreEverythingPasses) {
  TrustCalibrationOptions options;
  TrustModel model;
  TrustCalibrationReport report;
  std::string error;
  ASSERT_TRUE(FitTrustModel(options, SyntheticSamples(100, 2, 3), &model, &report, &error));
  EXPECT_NE(report.reason.find("too few"), std::string::npos);
  TrustEvidence weak;
  EXPECT_GE(model.Score(weak), model.min_score);
  options.ridge = -1;
  EXPECT_FALSE(FitTrustModel(options, {}, &model, &report, &error));
}

TEST(TrustCalibration, CovarianceCoversTheHeldOutErrors) {
  // Errors four times (in sigma) larger than the residual covariance says, plus a 1 cm
  // position error that no residual sees.
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  std::vector<TrustSample> samples;
  for (int i = 0; i < 400; ++i) {
    TrustSample s;
    s.localised = true;
    s.covariance_valid = true;
    const double sigma = 1e-3 * (1 + i % 5);
    s.covariance = Matrix6d::Identity() * sigma * sigma;
    for (int k = 0; k < 6; ++k) s.error(k) = 4 * sigma * n(rng);
    for (int k = 3; k < 6; ++k) s.error(k) += 0.01 * n(rng);
    s.position_m = s.error.tail<3>().norm();
    s.rotation_deg = s.error.head<3>().norm() * 180 / M_PI;
    samples.push_back(s);
  }
  TrustCalibrationOptions options;
  options.positive_max_position_m = 1.0;  // every sample is a positive
  options.positive_max_rotation_deg = 10.0;
  TrustModel model;
  TrustCalibrationReport report;
  std::string error;
  ASSERT_TRUE(FitCovarianceCalibration(options, samples, &model, &report, &error)) << error;
  EXPECT_TRUE(model.valid);
  EXPECT_EQ(report.covariance_samples, 400);
  EXPECT_LT(report.coverage_before, 0.2);
  EXPECT_GE(report.coverage_after, 0.95);
  EXPECT_LE(report.coverage_after, 0.99);
  EXPECT_GT(model.covariance_scale, 4);
  EXPECT_GT(model.position_floor_m2, 1e-5);
  // A fresh draw from the same errors is covered about as well.
  int inside = 0;
  for (int i = 0; i < 400; ++i) {
    const double sigma = 1e-3 * (1 + i % 5);
    Eigen::Matrix<double, 6, 1> e;
    for (int k = 0; k < 6; ++k) e(k) = 4 * sigma * n(rng) + (k >= 3 ? 0.01 * n(rng) : 0.0);
    inside += Nees(e, model.CalibrateCovariance(Matrix6d::Identity() * sigma * sigma)) <=
              kChi2Dof6Quantile95;
  }
  EXPECT_GT(inside, 0.9 * 400);
}

TEST(Nees, ErrorVectorFollowsTheCovarianceConvention) {
  Rigid3d gt;
  gt.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()));
  gt.translation = Eigen::Vector3d(1, 2, 3);
  // world_from_cam_est = (Exp(dtheta) R_wc, c + dc).
  const Eigen::Vector3d dtheta(0.01, -0.02, 0.005), dc(0.1, 0, -0.2);
  const Eigen::Quaterniond world_from_cam =
      Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized())) *
      gt.rotation.inverse();
  Rigid3d est;
  est.rotation = world_from_cam.inverse();
  est.translation = -(est.rotation * (ProjectionCenter(gt) + dc));
  const Eigen::Matrix<double, 6, 1> e = PoseErrorVector(gt, est);
  EXPECT_LT((e.head<3>() - dtheta).norm(), 1e-12);
  EXPECT_LT((e.tail<3>() - dc).norm(), 1e-12);
  EXPECT_NEAR(Nees(e, Matrix6d::Identity()), e.squaredNorm(), 1e-12);
  EXPECT_TRUE(std::isinf(Nees(e, Matrix6d::Zero())));
}

}  // namespace
}  // namespace air_hloc
