#include "air_hloc/eval/metrics.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "air_hloc/eval/localise_log.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"
#include "support/temp_dir.h"

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;

using testing::TempDir;

// A camera at centre c with world_from_cam rotation r, as cam_from_world.
Rigid3d CamFromWorld(const Eigen::Quaterniond& world_from_cam_rotation, const Eigen::Vector3d& c) {
  return Rigid3d(world_from_cam_rotation, c).Inverse();
}

PosedImage GroundTruth(const std::string& name, const Rigid3d& cam_from_world) {
  PosedImage image;
  image.name = name;
  image.has_pose = true;
  image.cam_from_world = cam_from_world;
  return image;
}

TEST(MetricsTest, PoseErrorsOfKnownPoses) {
  const Eigen::Quaterniond r_gt(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  const Eigen::Vector3d c_gt(1, 2, 1.5);
  PosedImageSet gt;
  gt.images.push_back(GroundTruth("seq-05/frame-000000.color.jpg", CamFromWorld(r_gt, c_gt)));
  gt.images.push_back(GroundTruth("seq-05/frame-000001.color.jpg", CamFromWorld(r_gt, c_gt)));
  gt.images.push_back(GroundTruth("seq-05/frame-000002.color.jpg", CamFromWorld(r_gt, c_gt)));

  // Estimate 0: centre moved by (0.3, 0.4, 0) = 0.5 m, rotated 10 deg about the camera's y.
  const Eigen::Quaterniond r_est =
      r_gt * Eigen::Quaterniond(Eigen::AngleAxisd(10 * kPi / 180, Eigen::Vector3d::UnitY()));
  std::vector<PoseResult> results(2);
  results[0].name = "seq-05/frame-000000.color.jpg";
  results[0].cam_from_world = CamFromWorld(r_est, c_gt + Eigen::Vector3d(0.3, 0.4, 0));
  // Estimate 1 is exact and named without the image suffix; frame 2 is not localised.
  results[1].name = "seq-05/frame-000001";
  results[1].cam_from_world = CamFromWorld(r_gt, c_gt);

  std::vector<PoseError> errors;
  std::string error;
  ASSERT_TRUE(ComputePoseErrors(results, gt, &errors, &error)) << error;
  ASSERT_EQ(errors.size(), 3u);
  EXPECT_TRUE(errors[0].localised);
  EXPECT_NEAR(errors[0].position_m, 0.5, 1e-9);
  EXPECT_NEAR(errors[0].rotation_deg, 10.0, 1e-6);
  EXPECT_TRUE(errors[1].localised);
  EXPECT_NEAR(errors[1].position_m, 0.0, 1e-9);
  EXPECT_NEAR(errors[1].rotation_deg, 0.0, 1e-4);
  EXPECT_FALSE(errors[2].localised);
  EXPECT_EQ(errors[2].name, "seq-05/frame-000002.color.jpg");
}

TEST(MetricsTest, ComputePoseErrorsRejectsBadInput) {
  PosedImageSet gt;
  gt.images.push_back(GroundTruth("a.color.jpg", Rigid3d()));
  std::vector<PoseError> errors;
  std::string error;

  std::vector<PoseResult> unknown(1);
  unknown[0].name = "b.color.jpg";
  EXPECT_FALSE(ComputePoseErrors(unknown, gt, &errors, &error));
  EXPECT_NE(error.find("b.color.jpg"), std::string::npos) << error;

  std::vector<PoseResult> twice(2);
  twice[0].name = "a.color.jpg";
  twice[1].name = "a";
  EXPECT_FALSE(ComputePoseErrors(twice, gt, &errors, &error));
  EXPECT_NE(error.find("a.color.jpg"), std::string::npos) << error;

  gt.images[0].has_pose = false;
  EXPECT_FALSE(ComputePoseErrors({}, gt, &errors, &error));
}

PoseError Err(double m, double deg, bool localised = true) {
  PoseError e;
  e.localised = localised;
  e.position_m = m;
  e.rotation_deg = deg;
  return e;
}

TEST(MetricsTest, SummaryCountsUnlocalisedAsFailures) {
  // Localised: (0.1, 1), (0.3, 3), (0.2, 6), (6, 20); two unlocalised with tiny "errors"
  // that must not count.
  const std::vector<PoseError> errors = {Err(0.1, 1), Err(0.3, 3),      Err(0.2, 6),
                                         Err(6, 20),  Err(0, 0, false), Err(0, 0, false)};
  const EvaluationSummary s = Summarise(errors, DefaultRecallThresholds());
  EXPECT_EQ(s.num_queries, 6);
  EXPECT_EQ(s.num_localised, 4);
  EXPECT_NEAR(s.median_position_m, 0.25, 1e-12);   // median of 0.1, 0.2, 0.3, 6
  EXPECT_NEAR(s.median_rotation_deg, 4.5, 1e-12);  // median of 1, 3, 6, 20
  EXPECT_NEAR(s.mean_position_m, 6.6 / 4, 1e-12);
  EXPECT_NEAR(s.mean_rotation_deg, 30.0 / 4, 1e-12);
  ASSERT_EQ(s.thresholds.size(), 3u);
  ASSERT_EQ(s.recalls.size(), 3u);
  EXPECT_NEAR(s.recalls[0], 1.0 / 6, 1e-12);  // (0.25 m, 2 deg): only (0.1, 1)
  EXPECT_NEAR(s.recalls[1], 2.0 / 6, 1e-12);  // (0.5 m, 5 deg): + (0.3, 3)
  EXPECT_NEAR(s.recalls[2], 3.0 / 6, 1e-12);  // (5 m, 10 deg): + (0.2, 6)

  const EvaluationSummary none = Summarise({Err(0, 0, false)}, DefaultRecallThresholds());
  EXPECT_EQ(none.num_localised, 0);
  EXPECT_TRUE(std::isnan(none.median_position_m));
  EXPECT_EQ(none.recalls[0], 0.0);
  const EvaluationSummary empty = Summarise({}, DefaultRecallThresholds());
  EXPECT_EQ(empty.recalls[2], 0.0);
}

TEST(MetricsTest, NeesOfResultsWithCovariances) {
  PosedImageSet gt;
  gt.images.push_back(GroundTruth("seq-05/frame-000000.color.jpg", Rigid3d()));
  gt.images.push_back(GroundTruth("seq-05/frame-000001.color.jpg", Rigid3d()));
  gt.images.push_back(GroundTruth("seq-05/frame-000002.color.jpg", Rigid3d()));
  // Camera centres 0.1 m and 1 m off along x; identity covariance scaled to 0.01 m^2.
  std::vector<PoseResult> results = {
      {"seq-05/frame-000000.color.jpg",
       Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.1, 0, 0))},
      {"seq-05/frame-000001.color.jpg",
       Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-1.0, 0, 0))},
      {"seq-05/frame-000002.color.jpg", Rigid3d()}};
  const Eigen::Matrix<double, 6, 6> c = Eigen::Matrix<double, 6, 6>::Identity() * 0.01;
  std::vector<PoseCovariance> covariances = {{results[0].name, c}, {results[1].name, c}};
  std::vector<PoseError> errors;
  std::string error;
  ASSERT_TRUE(ComputePoseErrors(results, covariances, gt, &errors, &error)) << error;
  EXPECT_NEAR(errors[0].nees, 1.0, 1e-9);
  EXPECT_NEAR(errors[1].nees, 100.0, 1e-9);
  EXPECT_FALSE(errors[2].has_covariance);
  const NeesSummary n = SummariseNees(errors);
  EXPECT_EQ(n.num_localised, 3);
  EXPECT_EQ(n.num_with_covariance, 2);
  EXPECT_DOUBLE_EQ(n.inside_95, 0.5);
  // A covariance without a result is an error.
  covariances.push_back({"seq-05/frame-000009.color.jpg", c});
  EXPECT_FALSE(ComputePoseErrors(results, covariances, gt, &errors, &error));
  EXPECT_NE(error.find("frame-000009"), std::string::npos) << error;
}

TEST(MetricsTest, DefaultThresholdsAreThePapers) {
  const std::vector<RecallThreshold> t = DefaultRecallThresholds();
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].meters, 0.25);
  EXPECT_DOUBLE_EQ(t[0].degrees, 2);
  EXPECT_DOUBLE_EQ(t[1].meters, 0.5);
  EXPECT_DOUBLE_EQ(t[1].degrees, 5);
  EXPECT_DOUBLE_EQ(t[2].meters, 5);
  EXPECT_DOUBLE_EQ(t[2].degrees, 10);
}

TEST(MetricsTest, MedianAndPercentile) {
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(Median({5}), 5);
  EXPECT_TRUE(std::isnan(Median({})));
  const std::vector<double> v = {10, 0, 30, 20, 40};
  EXPECT_DOUBLE_EQ(Percentile(v, 0), 0);
  EXPECT_DOUBLE_EQ(Percentile(v, 100), 40);
  EXPECT_DOUBLE_EQ(Percentile(v, 25), 10);
  EXPECT_DOUBLE_EQ(Percentile(v, 90), 36);
  EXPECT_DOUBLE_EQ(Percentile(v, 150), 40);
  EXPECT_TRUE(std::isnan(Percentile({}, 50)));
}

// Splits one CSV line, honouring quotes.
std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        fields.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      fields.emplace_back();
    } else {
      fields.back() += c;
    }
  }
  return fields;
}

TEST(LocaliseLogTest, WritesHeaderAndRows) {
  EXPECT_STREQ(kLocaliseLogHeader,
               "name,score,difficulty,k,k_star,matches,inliers,success,t_features_ms,"
               "t_retrieval_ms,t_matching_ms,t_pose_ms");
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  std::vector<LocaliseLogRow> rows(3);
  rows[0].name = "seq-05/frame-000000.color.jpg";
  rows[0].result.status = LocaliseStatus::kLocalised;
  rows[0].result.score = 0.71;
  rows[0].result.difficulty = Difficulty::kEasy;
  rows[0].result.k = 10;
  rows[0].result.k_star = 5;
  rows[0].result.pose.num_matches = 812;
  rows[0].result.pose.num_inliers = 301;
  rows[0].result.pairs_matched = 5;
  rows[0].result.pose.num_correspondences = 640;
  rows[0].result.times.features_ms = 12.5;
  rows[0].result.times.pose_ms = 3.25;
  rows[0].result.pose.distinct_support = 37.5;
  rows[0].result.pose.confidence = 0.875;
  rows[0].result.escalated = true;
  rows[0].result.trust_score = 0.25;
  rows[0].result.trust.off_plane = 0.5;
  rows[0].result.trust.supporting_images = 3;
  rows[0].result.pose.covariance_valid = true;
  rows[0].result.prior_demoted = 2;
  rows[0].result.trust.map_agreement = 0.75;
  rows[0].result.trust.view_agreement = 0.625;
  rows[0].result.trust.verified_view = 0.875;
  rows[0].result.trust.depth_spread = 1.5;
  rows[0].result.trust.inliers = 333;
  rows[0].result.trust.inlier_ratio = 0.8125;
  rows[0].result.prior_mahalanobis2 = 4.5;
  rows[0].result.prior_supported = true;
  rows[1].name = "b";
  rows[1].result.difficulty = Difficulty::kMedium;
  rows[1].result.message = "too few inliers, 12 < 20 (\"weak\")";
  rows[2].name = "c,d";
  rows[2].result.difficulty = Difficulty::kHard;
  rows[2].result.message = "line\nbreak";

  const std::string path = dir.path() + "/log.csv";
  std::string error;
  ASSERT_TRUE(WriteLocaliseLog(path, rows, &error)) << error;
  std::string text;
  ASSERT_TRUE(ReadFileToString(path, &text, &error)) << error;
  const std::vector<std::string> lines = SplitLines(text);
  ASSERT_EQ(lines.size(), 4u);
  EXPECT_EQ(lines[0],
            std::string(kLocaliseLogHeader) +
                ",pairs_matched,correspondences,distinct_support,confidence,escalated,trust_score,"
                "off_plane,image_coverage,supporting_images,covariance_valid,prior_demoted,"
                "map_agreement,view_agreement,verified_view,depth_spread,evidence_inliers,"
                "evidence_inlier_ratio,prior_mahalanobis2,prior_supported,"
                "message");

  const std::vector<std::string> header = SplitCsv(lines[0]);
  const std::vector<std::string> r0 = SplitCsv(lines[1]);
  ASSERT_EQ(r0.size(), header.size());
  EXPECT_EQ(r0[0], rows[0].name);
  EXPECT_NEAR(std::stod(r0[1]), 0.71, 1e-6);
  EXPECT_EQ(r0[2], "easy");
  EXPECT_EQ(r0[3], "10");
  EXPECT_EQ(r0[4], "5");
  EXPECT_EQ(r0[5], "812");
  EXPECT_EQ(r0[6], "301");
  EXPECT_EQ(r0[7], "1");
  EXPECT_NEAR(std::stod(r0[8]), 12.5, 1e-9);
  EXPECT_NEAR(std::stod(r0[11]), 3.25, 1e-9);
  EXPECT_EQ(r0[12], "5");
  EXPECT_EQ(r0[13], "640");
  EXPECT_NEAR(std::stod(r0[14]), 37.5, 1e-9);
  EXPECT_NEAR(std::stod(r0[15]), 0.875, 1e-9);
  EXPECT_EQ(r0[16], "1");
  EXPECT_NEAR(std::stod(r0[17]), 0.25, 1e-9);
  EXPECT_NEAR(std::stod(r0[18]), 0.5, 1e-9);
  EXPECT_EQ(r0[20], "3");
  EXPECT_EQ(r0[21], "1");
  EXPECT_EQ(r0[22], "2");
  EXPECT_NEAR(std::stod(r0[23]), 0.75, 1e-9);
  EXPECT_NEAR(std::stod(r0[24]), 0.625, 1e-9);
  EXPECT_NEAR(std::stod(r0[25]), 0.875, 1e-9);
  EXPECT_NEAR(std::stod(r0[26]), 1.5, 1e-9);
  EXPECT_EQ(r0[27], "333");
  EXPECT_NEAR(std::stod(r0[28]), 0.8125, 1e-9);
  EXPECT_NEAR(std::stod(r0[29]), 4.5, 1e-9);
  EXPECT_EQ(r0[30], "1");
  const size_t message = header.size() - 1;  // the last column
  EXPECT_EQ(header[message], "message");
  EXPECT_EQ(r0[message], "");

  const std::vector<std::string> r1 = SplitCsv(lines[2]);
  ASSERT_EQ(r1.size(), header.size());
  EXPECT_EQ(r1[2], "medium");
  EXPECT_EQ(r1[7], "0");
  EXPECT_EQ(r1[16], "0");
  EXPECT_EQ(r1[17], "-1.0000");  // no trust model
  EXPECT_EQ(r1[21], "0");
  EXPECT_EQ(r1[message], rows[1].result.message);

  const std::vector<std::string> r2 = SplitCsv(lines[3]);
  ASSERT_EQ(r2.size(), header.size());
  EXPECT_EQ(r2[0], "c,d");
  EXPECT_EQ(r2[2], "hard");
  EXPECT_EQ(r2[message], "line break");
}

}  // namespace
}  // namespace air_hloc
