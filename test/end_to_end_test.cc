// The whole pipeline on a generated scene: build a map, localise the queries in fixed-k
// and AIR modes, compare with the exact ground truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/eval/metrics.h"
#include "air_hloc/localiser.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

struct RunStats {
  EvaluationSummary summary;
  double retrieved_ratio = 0;
  int localised = 0;
  std::vector<double> scores;
};

class EndToEndTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    map_ = &testing::SmallSceneMap().map;
    queries_ = &testing::SmallSceneMap().queries;
    ASSERT_GT(map_->NumImages(), 0);
  }

  RunStats Run(const LocaliserOptions& options) {
    Localiser localiser(*map_, options);
    std::vector<PoseResult> results;
    RunStats stats;
    for (const PosedImage& q : queries_->images) {
      const cv::Mat image = cv::imread(q.image_path);
      LocaliseResult r;
      EXPECT_TRUE(localiser.Localise(image, queries_->cameras[q.camera_id], &r)) << r.message;
      stats.retrieved_ratio += static_cast<double>(r.k_star) / r.k / queries_->images.size();
      stats.scores.push_back(r.score);
      if (r.localised()) results.push_back({q.name, r.pose.cam_from_world});
    }
    std::vector<PoseError> errors;
    std::string error;
    EXPECT_TRUE(ComputePoseErrors(results, *queries_, &errors, &error)) << error;
    stats.summary = Summarise(errors, DefaultRecallThresholds());
    stats.localised = static_cast<int>(results.size());
    return stats;
  }

  static const Map* map_;
  static const PosedImageSet* queries_;
};
const Map* EndToEndTest::map_ = nullptr;
const PosedImageSet* EndToEndTest::queries_ = nullptr;

TEST_F(EndToEndTest, FixedAndAirLocaliseAccurately) {
  LocaliserOptions fixed;
  fixed.air.mode = RetrievalMode::kFixed;
  fixed.air.k = 10;
  const RunStats f = Run(fixed);
  EXPECT_LT(f.summary.median_position_m, 0.05);
  EXPECT_LT(f.summary.median_rotation_deg, 1.0);
  EXPECT_GE(f.summary.recalls[0], 0.9);
  EXPECT_DOUBLE_EQ(f.retrieved_ratio, 1.0);

  // AIR with thresholds inside this scene's score range (its 25th and 50th percentiles):
  // easy and medium queries exist, so the retrieved ratio drops below 1, and recall stays
  // that of fixed k.
  LocaliserOptions air = fixed;
  air.air.mode = RetrievalMode::kAir;
  air.use_calibrated_thresholds = false;
  air.air.gamma_low = Percentile(f.scores, 25);
  air.air.gamma_high = Percentile(f.scores, 50);
  const RunStats a = Run(air);
  EXPECT_LT(a.retrieved_ratio, 1.0);
  EXPECT_EQ(a.summary.recalls[0], f.summary.recalls[0]);
  EXPECT_LT(a.summary.median_position_m, 0.05);
  EXPECT_LT(a.summary.median_rotation_deg, 1.0);
}

TEST_F(EndToEndTest, AfterRetrievalHookCanStopAQuery) {
  LocaliserOptions options;
  options.air.k = 6;
  Localiser localiser(*map_, options);
  const PosedImage& q = queries_->images.front();
  const cv::Mat image = cv::imread(q.image_path);
  const Camera& camera = queries_->cameras[q.camera_id];
  int calls = 0;
  LocaliseResult seen;
  LocaliseResult r;
  // Stopping: nothing is matched and the query is reported unlocalised.
  ASSERT_TRUE(localiser.Localise(image, camera, &r, [&](const LocaliseResult& partial) {
    ++calls;
    seen = partial;
    return false;
  }));
  EXPECT_EQ(calls, 1);
  EXPECT_FALSE(r.localised());
  EXPECT_EQ(r.pairs_matched, 0);
  EXPECT_EQ(r.pose.num_matches, 0);
  EXPECT_FALSE(r.message.empty());
  // The hook saw the retrieval stage's outcome.
  EXPECT_EQ(seen.k, 6);
  EXPECT_EQ(seen.retrieved.size(), 6u);
  EXPECT_GT(seen.k_star, 0);
  EXPECT_NEAR(seen.score, r.score, 1e-12);
  // Continuing: the same query localises as without a hook.
  ASSERT_TRUE(localiser.Localise(image, camera, &r, [](const LocaliseResult&) { return true; }));
  EXPECT_TRUE(r.localised()) << r.message;
  EXPECT_GT(r.pairs_matched, 0);
}

TEST_F(EndToEndTest, OutOfMapImageIsNotLocalised) {
  LocaliserOptions options;
  Localiser localiser(*map_, options);
  const Camera& camera = queries_->cameras[0];
  cv::Mat noise(camera.height, camera.width, CV_8UC3);
  cv::RNG rng(3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(noise, camera, &r));
  EXPECT_FALSE(r.localised());
  EXPECT_FALSE(r.message.empty());
  cv::Mat blank(camera.height, camera.width, CV_8UC3, cv::Scalar(128, 128, 128));
  ASSERT_TRUE(localiser.Localise(blank, camera, &r));
  EXPECT_FALSE(r.localised());
  // A size mismatch is bad input, not a failed localisation.
  cv::Mat small(10, 10, CV_8UC3, cv::Scalar(0, 0, 0));
  EXPECT_FALSE(localiser.Localise(small, camera, &r));
  EXPECT_NE(r.message.find("does not match"), std::string::npos);
}

}  // namespace
}  // namespace air_hloc
