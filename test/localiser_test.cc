// Localiser units: the matching schedule (AIR's k*, early exit, escalation) and guided
// matching. The whole pipeline's accuracy is in end_to_end_test.cc.
#include "air_hloc/localiser.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/eval/metrics.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

class LocaliserTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    map_ = &testing::SmallSceneMap().map;
    queries_ = &testing::SmallSceneMap().queries;
    ASSERT_GT(map_->NumImages(), 0);
  }

  static LocaliserOptions AirOptionsFor(bool early_exit, bool escalate) {
    LocaliserOptions o;
    o.air.mode = RetrievalMode::kAir;
    o.air.k = 10;
    o.use_calibrated_thresholds = false;
    o.early_exit.enabled = early_exit;
    o.escalate_on_failure = escalate;
    o.escalate_unverified = escalate;
    o.num_threads = 1;
    return o;
  }

  // Runs the schedule with poses that succeed from `succeed_from` pairs on; records the
  // largest n asked of match_first.
  static MatchSchedule FakeSchedule(const Localiser& localiser, int k, int k_star, int succeed_from,
                                    int* matched) {
    AirDecision decision;
    decision.k = k;
    decision.k_star = k_star;
    std::vector<PairMatches> pairs;
    std::map<int, LocaliseResult> poses;
    *matched = 0;
    LocalFeatures query;
    return localiser.RunMatchSchedule(
        query, map_->cameras[0], decision, pairs,
        [&](int n) {
          *matched = std::max(*matched, n);
          pairs.resize(std::max<size_t>(pairs.size(), n));
        },
        [&](int n) -> const LocaliseResult& {
          LocaliseResult& r = poses[n];
          r.success = n >= succeed_from;
          return r;
        });
  }

  static const Map* map_;
  static const PosedImageSet* queries_;
};
const Map* LocaliserTest::map_ = nullptr;
const PosedImageSet* LocaliserTest::queries_ = nullptr;

TEST_F(LocaliserTest, ScheduleMatchesKStarWhenThosePairsLocalise) {
  Localiser localiser(*map_, AirOptionsFor(false, true));
  int matched = 0;
  const MatchSchedule s = FakeSchedule(localiser, 10, 5, 1, &matched);
  EXPECT_EQ(s.pairs_used, 5);
  EXPECT_FALSE(s.escalated);
  EXPECT_EQ(matched, 5);
}

TEST_F(LocaliserTest, ScheduleEscalatesToKWhenKStarFails) {
  Localiser escalating(*map_, AirOptionsFor(false, true));
  int matched = 0;
  MatchSchedule s = FakeSchedule(escalating, 10, 5, 8, &matched);
  EXPECT_EQ(s.pairs_used, 10);
  EXPECT_TRUE(s.escalated);
  EXPECT_EQ(matched, 10);

  // Without escalation the query stays at k* (and unlocalised).
  Localiser plain(*map_, AirOptionsFor(false, false));
  s = FakeSchedule(plain, 10, 5, 8, &matched);
  EXPECT_EQ(s.pairs_used, 5);
  EXPECT_FALSE(s.escalated);
  EXPECT_EQ(matched, 5);

  // With early exit too: no candidate verifies, k* is reached, then the rest of k.
  Localiser both(*map_, AirOptionsFor(true, true));
  s = FakeSchedule(both, 10, 5, 8, &matched);
  EXPECT_EQ(s.pairs_used, 10);
  EXPECT_TRUE(s.escalated);
}

TEST_F(LocaliserTest, FixedModeNeverEscalatesOrExitsEarly) {
  LocaliserOptions o = AirOptionsFor(true, true);
  o.air.mode = RetrievalMode::kFixed;
  Localiser localiser(*map_, o);
  int matched = 0;
  // A query that never localises still uses exactly k pairs.
  const MatchSchedule s = FakeSchedule(localiser, 10, 10, 100, &matched);
  EXPECT_EQ(s.pairs_used, 10);
  EXPECT_FALSE(s.escalated);
}

TEST_F(LocaliserTest, EarlyExitStopsBeforeKStarOnAVerifiedPose) {
  const LocaliserOptions options = AirOptionsFor(true, false);
  Localiser localiser(*map_, options);
  int stopped_early = 0;
  for (const PosedImage& q : queries_->images) {
    const cv::Mat image = cv::imread(q.image_path);
    const Camera& camera = queries_->cameras[q.camera_id];
    LocaliseResult r;
    ASSERT_TRUE(localiser.Localise(image, camera, &r)) << r.message;
    ASSERT_LE(r.pairs_matched, r.k_star);
    if (r.success && r.pairs_matched < r.k_star) ++stopped_early;

    // A confidence gate nothing passes turns early exit off in effect...
    LocaliserOptions strict = options;
    strict.early_exit.min_confidence = 1.0;
    LocaliseResult s;
    ASSERT_TRUE(Localiser(*map_, strict).Localise(image, camera, &s));
    EXPECT_EQ(s.pairs_matched, s.k_star) << q.name;
    EXPECT_FALSE(s.escalated);
    // ...and with escalate_unverified every such query goes on to k.
    strict.escalate_unverified = true;
    ASSERT_TRUE(Localiser(*map_, strict).Localise(image, camera, &s));
    EXPECT_EQ(s.pairs_matched, s.k) << q.name;
    EXPECT_EQ(s.escalated, s.k > s.k_star) << q.name;
  }
  EXPECT_GT(stopped_early, 0);
}

// Early exit steps by batch_size, not by the thread count: the same pairs and the same pose
// on any machine.
TEST_F(LocaliserTest, ResultsDoNotDependOnTheThreadCount) {
  LocaliserOptions one = AirOptionsFor(true, true);
  LocaliserOptions four = one;
  four.num_threads = 4;
  Localiser a(*map_, one), b(*map_, four);
  for (size_t i = 0; i < queries_->images.size(); i += 4) {
    const PosedImage& q = queries_->images[i];
    const cv::Mat image = cv::imread(q.image_path);
    const Camera& camera = queries_->cameras[q.camera_id];
    LocaliseResult ra, rb;
    ASSERT_TRUE(a.Localise(image, camera, &ra));
    ASSERT_TRUE(b.Localise(image, camera, &rb));
    EXPECT_EQ(ra.pairs_matched, rb.pairs_matched) << q.name;
    EXPECT_EQ(ra.success, rb.success) << q.name;
    if (ra.success && rb.success) {
      EXPECT_LT(PositionErrorMeters(ra.cam_from_world, rb.cam_from_world), 1e-9) << q.name;
    }
  }
}

TEST_F(LocaliserTest, GuidedMatchingAddsInliersAndKeepsThePoseAccurate) {
  LocaliserOptions with = AirOptionsFor(true, true);
  LocaliserOptions without = with;
  without.guided.enabled = false;
  Localiser guided(*map_, with), plain(*map_, without);
  std::vector<double> err_guided, err_plain;
  int added = 0;
  for (const PosedImage& q : queries_->images) {
    const cv::Mat image = cv::imread(q.image_path);
    const Camera& camera = queries_->cameras[q.camera_id];
    LocaliseResult a, b;
    ASSERT_TRUE(guided.Localise(image, camera, &a));
    ASSERT_TRUE(plain.Localise(image, camera, &b));
    ASSERT_EQ(a.success, b.success) << q.name;  // guided matching never decides success
    EXPECT_EQ(b.num_guided, 0);
    if (!a.success) continue;
    EXPECT_GE(a.num_inliers, b.num_inliers) << q.name;
    added += a.num_guided > 0;
    err_guided.push_back(PositionErrorMeters(q.cam_from_world, a.cam_from_world));
    err_plain.push_back(PositionErrorMeters(q.cam_from_world, b.cam_from_world));
  }
  ASSERT_FALSE(err_guided.empty());
  EXPECT_GT(added, static_cast<int>(err_guided.size()) / 2);
  EXPECT_LT(Percentile(err_guided, 50), 0.05);
  // More inliers from the same pairs: not less accurate. This scene is localised to under
  // a millimetre either way, so the slack is 10% plus 0.5 mm of noise floor.
  EXPECT_LE(Percentile(err_guided, 50), 1.1 * Percentile(err_plain, 50) + 5e-4);
}

TEST_F(LocaliserTest, PolishLeavesAnUnlocalisedResultAlone) {
  Localiser localiser(*map_, AirOptionsFor(true, true));
  const PosedImage& q = queries_->images.front();
  LocalFeatures features;
  Eigen::VectorXf global;
  std::string error;
  ASSERT_TRUE(localiser.ExtractQuery(cv::imread(q.image_path), &features, &global, &error));
  LocaliseResult r;
  r.success = false;
  r.cam_from_world.translation = Eigen::Vector3d(1, 2, 3);
  localiser.PolishPose(features, queries_->cameras[q.camera_id], {0, 1, 2}, {}, &r);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.num_guided, 0);
  EXPECT_EQ(r.cam_from_world.translation, Eigen::Vector3d(1, 2, 3));
}

TEST_F(LocaliserTest, PolishSurvivesATinyRadiusAndANonFinitePose) {
  // A radius of 1e-7 px made the grid width overflow int (undefined), and projections of a
  // NaN pose were cast to int unchecked.
  LocaliserOptions options = AirOptionsFor(true, true);
  options.guided.radius_px = 1e-7;
  Localiser localiser(*map_, options);
  const PosedImage& q = queries_->images.front();
  const Camera& camera = queries_->cameras[q.camera_id];
  const cv::Mat image = cv::imread(q.image_path);
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(image, camera, &r));
  EXPECT_TRUE(r.success) << r.message;

  LocalFeatures features;
  Eigen::VectorXf global;
  std::string error;
  ASSERT_TRUE(localiser.ExtractQuery(image, &features, &global, &error));
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), 1e300}) {
    LocaliseResult nan_pose;
    nan_pose.success = true;
    nan_pose.num_inliers = 1000000;  // nothing to gain: refinement is not tried
    nan_pose.cam_from_world.translation = Eigen::Vector3d(bad, 0, 1);
    localiser.PolishPose(features, camera, {0, 1, 2}, {}, &nan_pose);
    EXPECT_EQ(nan_pose.num_guided, 0);
  }
}

TEST_F(LocaliserTest, PerCallKOverrideLeavesTheLocaliserAlone) {
  LocaliserOptions options = AirOptionsFor(false, false);
  Localiser localiser(*map_, options);
  const PosedImage& q = queries_->images.front();
  const Camera& camera = queries_->cameras[q.camera_id];
  const cv::Mat image = cv::imread(q.image_path);
  LocaliseResult base, three, huge, again;
  ASSERT_TRUE(localiser.Localise(image, camera, &base));
  EXPECT_EQ(base.k, std::min(10, map_->NumImages()));
  LocaliseOverrides k3;
  k3.k = 3;
  ASSERT_TRUE(localiser.Localise(image, camera, k3, &three));
  EXPECT_EQ(three.k, 3);
  EXPECT_EQ(three.retrieved.size(), 3u);
  EXPECT_LE(three.pairs_matched, 3);
  // A k beyond the map is clamped to it, as the configured k is.
  LocaliseOverrides big;
  big.k = std::numeric_limits<int>::max();
  ASSERT_TRUE(localiser.Localise(image, camera, big, &huge));
  EXPECT_EQ(huge.k, map_->NumImages());
  // The localiser's own options are untouched.
  EXPECT_EQ(localiser.effective_air().k, 10);
  ASSERT_TRUE(localiser.Localise(image, camera, &again));
  EXPECT_EQ(again.k, base.k);
  EXPECT_EQ(again.retrieved, base.retrieved);
  LocaliseOverrides negative;
  negative.k = -1;
  EXPECT_FALSE(localiser.Localise(image, camera, negative, &again));
  EXPECT_NE(again.message.find("k override"), std::string::npos) << again.message;
}

TEST_F(LocaliserTest, OutOfRange3DIdsAreSkippedNotRead) {
  // The ids are validated at load, but a mapped file can change under the map later: every
  // read is checked. Here an in-memory map with ids far out of range (never validated).
  ASSERT_FALSE(map_->IsMemoryMapped());
  Map broken = *map_;
  for (MapImage& image : broken.images) {
    for (int64_t& id : image.point3d_ids) {
      if (id != kNoPoint3D) id += int64_t{1} << 40;
    }
  }
  Localiser localiser(broken, AirOptionsFor(true, true));
  const PosedImage& q = queries_->images.front();
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(cv::imread(q.image_path), queries_->cameras[q.camera_id], &r));
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.num_correspondences, 0);
}

TEST(GuidedMatchingOptions, CheckRejectsBadValues) {
  GuidedMatchingOptions o;
  EXPECT_NO_THROW(o.Check());
  o.radius_px = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = GuidedMatchingOptions();
  o.ratio = 1.5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = GuidedMatchingOptions();
  o.radius_px = std::numeric_limits<double>::infinity();
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
