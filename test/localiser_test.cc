// Localiser units: the matching schedule (AIR's k*, early exit, escalation) and guided
// matching. The whole pipeline's accuracy is in end_to_end_test.cc.
#include "air_hloc/localiser.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <thread>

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
    o.escalation_depth = 1;  // the tests of escalation beyond k set it
    o.num_threads = 1;
    return o;
  }

  // Query i of the scene, localised against map with options.
  static LocaliseResult LocaliseQuery(const Map& map, const LocaliserOptions& options,
                                      size_t i = 0) {
    const PosedImage& q = queries_->images[i];
    const Localiser localiser(map, options);
    LocaliseResult result;
    EXPECT_TRUE(
        localiser.Localise(cv::imread(q.image_path), queries_->cameras[q.camera_id], &result))
        << result.message;
    return result;
  }

  // A matcher with a strict ratio test, as a hard query meets it: the pairs' matches leave
  // parts of the view without an inlier, where the map's points are nonetheless; and
  // without_guided_finds, a similarity floor that only (nearly) identical descriptors reach.
  static LocaliserOptions StrictMatching(bool without_guided_finds) {
    LocaliserOptions options = AirOptionsFor(true, true);
    options.matcher.ratio = 0.5;
    if (without_guided_finds) options.guided.min_similarity = 1.0;
    return options;
  }

  // The schedule over num_ranked ranked images whose pose from n pairs is pose_of(n);
  // *matched gets the largest n asked of match_first.
  static MatchSchedule FakeDeepSchedule(const LocaliserOptions& options, int k, int k_star,
                                        int num_ranked,
                                        const std::function<PoseAttempt(int n)>& pose_of,
                                        int* matched,
                                        const std::function<bool(int n)>& trusted = nullptr) {
    AirDecision decision;
    decision.k = k;
    decision.k_star = k_star;
    std::map<int, PoseAttempt> poses;
    *matched = 0;
    ScheduleSteps steps;
    steps.num_ranked = num_ranked;
    steps.match_first = [&](int n) { *matched = std::max(*matched, n); };
    steps.pose_of_first = [&](int n) -> const PoseAttempt& {
      EXPECT_LE(n, *matched) << "pose of pairs not matched";
      return poses.emplace(n, pose_of(n)).first->second;
    };
    steps.count_agreeing = [](int, const Rigid3d&, int* total) {
      *total = 0;
      return 0;
    };
    steps.trusted = trusted;
    return RunMatchSchedule(options, options.air.mode, decision, steps);
  }

  // A pose from `from` pairs on, with the given inliers and confidence.
  static std::function<PoseAttempt(int)> PoseFrom(int from, int inliers, double confidence) {
    return [=](int n) {
      PoseAttempt a;
      a.success = n >= from;
      a.pose.num_inliers = a.success ? inliers : 0;
      a.pose.confidence = a.success ? confidence : 0;
      return a;
    };
  }

  // Runs the schedule with poses that succeed from `succeed_from` pairs on, over a ranking
  // of k (nothing beyond it); records the largest n asked of match_first.
  static MatchSchedule FakeSchedule(const Localiser& localiser, int k, int k_star, int succeed_from,
                                    int* matched) {
    return FakeDeepSchedule(localiser.options(), k, k_star, k, PoseFrom(succeed_from, 100, 0.9),
                            matched);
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

// Beyond k: 2k, then 3k, only while there is no pose, and never past the ranking.
TEST_F(LocaliserTest, ScheduleEscalatesBeyondKOnlyWhileKGivesNoPose) {
  LocaliserOptions o = AirOptionsFor(false, true);
  o.escalation_depth = 3;
  int matched = 0;
  MatchSchedule s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(8, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 10);  // k localises
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(15, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 20);
  EXPECT_EQ(s.deeper, 1);
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(100, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 30);
  EXPECT_EQ(matched, 30);
  // A weak pose at k is a pose: no escalation beyond k without escalate_weak_beyond_k.
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(8, 30, 0.5), &matched);
  EXPECT_EQ(s.pairs_used, 10);
  EXPECT_EQ(s.deeper, 0);
}

// A pose the trust model rejects is no pose: on to k, then beyond k, until one it trusts;
// without escalate_untrusted (or a model) the first pose stops the schedule.
TEST_F(LocaliserTest, ScheduleEscalatesWhileThePoseIsUntrusted) {
  LocaliserOptions o = AirOptionsFor(false, true);
  EXPECT_FALSE(o.escalate_untrusted);  // the default
  o.escalate_untrusted = true;
  o.escalation_depth = 3;
  int matched = 0;
  auto trusted_from = [](int from) { return [from](int n) { return n >= from; }; };
  // A pose from k* on, trusted only from 20 pairs: k* -> k -> 2k.
  MatchSchedule s =
      FakeDeepSchedule(o, 10, 5, 50, PoseFrom(1, 100, 0.9), &matched, trusted_from(20));
  EXPECT_TRUE(s.escalated);
  EXPECT_EQ(s.pairs_used, 20);
  EXPECT_EQ(s.deeper, 1);
  // Trusted at k* already: nothing more.
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(1, 100, 0.9), &matched, trusted_from(1));
  EXPECT_EQ(s.pairs_used, 5);
  // Never trusted: as far as escalation_depth goes, then reported as it is.
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(1, 100, 0.9), &matched, trusted_from(1000));
  EXPECT_EQ(s.pairs_used, 30);
  // Off: the pose at k* stops the schedule however the model judges it.
  o.escalate_untrusted = false;
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(1, 100, 0.9), &matched, trusted_from(20));
  EXPECT_EQ(s.pairs_used, 5);
  EXPECT_FALSE(s.escalated);
}

// With escalate_weak_beyond_k: on while the pose is missing or weak.
TEST_F(LocaliserTest, ScheduleEscalatesBeyondKWhileKGivesNoStrongPose) {
  LocaliserOptions o = AirOptionsFor(false, true);
  o.escalation_depth = 3;
  o.escalate_weak_beyond_k = true;
  int matched = 0;
  struct Case {
    int from, inliers, ranked, pairs, deeper;
  };
  const Case cases[] = {
      {1, 100, 50, 5, 0},     // k* localises: nothing more
      {8, 100, 50, 10, 0},    // k localises strongly: stops at k
      {15, 100, 50, 20, 1},   // k fails, 2k localises
      {25, 100, 50, 30, 2},   // 3k
      {100, 100, 50, 30, 2},  // never: stops at escalation_depth * k
      {100, 100, 14, 14, 1},  // the ranking ends at 14
      {8, 30, 50, 30, 2},     // a weak pose (30 < 60 inliers) at every depth
  };
  for (const Case& c : cases) {
    const MatchSchedule s =
        FakeDeepSchedule(o, 10, 5, c.ranked, PoseFrom(c.from, c.inliers, 0.9), &matched);
    EXPECT_EQ(s.pairs_used, c.pairs) << "from " << c.from << " inliers " << c.inliers;
    EXPECT_EQ(matched, c.pairs);
    EXPECT_EQ(s.deeper, c.deeper) << "from " << c.from;
  }
  // A pose that is not confident enough is weak too.
  MatchSchedule s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(8, 100, 0.5), &matched);
  EXPECT_EQ(s.pairs_used, 30);
  // Depth 1 stops at k; fixed mode never goes beyond k; nor does AIR without escalation.
  o.escalation_depth = 1;
  s = FakeDeepSchedule(o, 10, 5, 50, PoseFrom(100, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 10);
  o.escalation_depth = 3;
  LocaliserOptions fixed = o;
  fixed.air.mode = RetrievalMode::kFixed;
  s = FakeDeepSchedule(fixed, 10, 10, 50, PoseFrom(100, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 10);
  EXPECT_EQ(s.deeper, 0);
  LocaliserOptions plain = o;
  plain.escalate_on_failure = plain.escalate_unverified = false;
  s = FakeDeepSchedule(plain, 10, 5, 50, PoseFrom(100, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 5);
  s = FakeDeepSchedule(plain, 10, 10, 50, PoseFrom(15, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 10);
  // A hard query (k* = k) goes beyond k without an escalation to k.
  s = FakeDeepSchedule(o, 10, 10, 50, PoseFrom(15, 100, 0.9), &matched);
  EXPECT_EQ(s.pairs_used, 20);
  EXPECT_FALSE(s.escalated);
}

// Through the localiser: the map's ranking supplies the deeper images, and they are reported
// as retrieved.
TEST_F(LocaliserTest, EscalationBeyondKMatchesTheNextRetrievedImages) {
  LocaliserOptions o = AirOptionsFor(true, true);
  o.air.k = 3;
  o.escalation_depth = 3;
  o.escalate_weak_beyond_k = true;
  o.early_exit.min_confidence = 1.0;  // nothing verifies and no pose is strong: on to 3k
  ASSERT_GE(map_->NumImages(), 9);
  const Localiser localiser(*map_, o);
  const PosedImage& q = queries_->images[0];
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(cv::imread(q.image_path), queries_->cameras[q.camera_id], &r));
  EXPECT_EQ(r.k, 3);
  EXPECT_EQ(r.pairs_matched, 9);
  EXPECT_EQ(r.escalated_beyond_k, 2);
  ASSERT_EQ(r.retrieved.size(), 9u);
  ASSERT_EQ(r.retrieved_similarities.size(), 9u);
  EXPECT_TRUE(std::is_sorted(r.retrieved_similarities.rbegin(), r.retrieved_similarities.rend()));
  std::vector<int> unique = r.retrieved;
  std::sort(unique.begin(), unique.end());
  EXPECT_EQ(std::unique(unique.begin(), unique.end()), unique.end());
  // At depth 1 the same query stops at k.
  o.escalation_depth = 1;
  LocaliseResult at_k;
  ASSERT_TRUE(Localiser(*map_, o).Localise(cv::imread(q.image_path), queries_->cameras[q.camera_id],
                                           &at_k));
  EXPECT_EQ(at_k.pairs_matched, 3);
  EXPECT_EQ(at_k.escalated_beyond_k, 0);
  EXPECT_TRUE(std::equal(at_k.retrieved.begin(), at_k.retrieved.end(), r.retrieved.begin()));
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
    if (r.localised() && r.pairs_matched < r.k_star) ++stopped_early;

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
    EXPECT_EQ(ra.localised(), rb.localised()) << q.name;
    if (ra.localised() && rb.localised()) {
      EXPECT_LT(PositionErrorMeters(ra.pose.cam_from_world, rb.pose.cam_from_world), 1e-9)
          << q.name;
    }
  }
}

TEST_F(LocaliserTest, ConcurrentCallsOnOneLocaliserGiveTheSequentialResults) {
  // The node calls Localise from its image thread and its service thread at once.
  const Localiser localiser(*map_, AirOptionsFor(true, true));
  std::vector<cv::Mat> images;
  std::vector<const Camera*> cameras;
  for (size_t i = 0; i < queries_->images.size(); i += 5) {
    images.push_back(cv::imread(queries_->images[i].image_path));
    cameras.push_back(&queries_->cameras[queries_->images[i].camera_id]);
  }
  std::vector<LocaliseResult> sequential(images.size()), concurrent(images.size());
  for (size_t i = 0; i < images.size(); ++i)
    ASSERT_TRUE(localiser.Localise(images[i], *cameras[i], &sequential[i]));
  std::vector<std::thread> threads;
  for (int t = 0; t < 3; ++t) {
    threads.emplace_back([&, t] {
      for (size_t i = t; i < images.size(); i += 3)
        localiser.Localise(images[i], *cameras[i], &concurrent[i]);
    });
  }
  for (std::thread& t : threads) t.join();
  int localised = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    EXPECT_EQ(concurrent[i].status, sequential[i].status) << i;
    EXPECT_EQ(concurrent[i].pairs_matched, sequential[i].pairs_matched) << i;
    EXPECT_EQ(concurrent[i].pose.cam_from_world.translation,
              sequential[i].pose.cam_from_world.translation)
        << i;
    localised += sequential[i].localised();
  }
  EXPECT_GT(localised, 0);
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
    ASSERT_EQ(a.localised(), b.localised()) << q.name;  // guided matching never decides success
    EXPECT_EQ(b.pose.num_guided, 0);
    if (!a.localised()) continue;
    EXPECT_GE(a.pose.num_inliers, b.pose.num_inliers) << q.name;
    added += a.pose.num_guided > 0;
    err_guided.push_back(PositionErrorMeters(q.cam_from_world, a.pose.cam_from_world));
    err_plain.push_back(PositionErrorMeters(q.cam_from_world, b.pose.cam_from_world));
  }
  ASSERT_FALSE(err_guided.empty());
  EXPECT_GT(added, static_cast<int>(err_guided.size()) / 2);
  EXPECT_LT(Percentile(err_guided, 50), 0.05);
  // More inliers from the same pairs: not less accurate. This scene is localised to under
  // a millimetre either way, so the slack is 10% plus 0.5 mm of noise floor.
  EXPECT_LE(Percentile(err_guided, 50), 1.1 * Percentile(err_plain, 50) + 5e-4);
}

// Two keypoints of a 640 x 480 pinhole query under the identity pose, with unit
// descriptors along the first two axes.
struct GuidedScene {
  Camera camera;
  LocalFeatures query;
  DescriptorMatrix db = DescriptorMatrix::Identity(2, 4);
  GuidedScene() {
    camera.model = CameraModel::kPinhole;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500, 500, 320, 240};
    query.keypoints.resize(2, 2);
    query.keypoints << 100, 100, 300, 200;
    query.descriptors = DescriptorMatrix::Identity(2, 4);
  }
  // The world point (at depth 1) that projects to pixel (x, y).
  Eigen::Vector3d PointAt(double x, double y) const {
    return Eigen::Vector3d((x - 320) / 500, (y - 240) / 500, 1);
  }
};

TEST_F(LocaliserTest, GuidedMatcherTakesTheSimilarKeypointNearTheProjectionOnly) {
  GuidedScene g;
  const GuidedMatcher matcher(GuidedMatchingOptions(), g.query, g.camera, Rigid3d());
  EXPECT_EQ(matcher.Match(g.PointAt(100.5, 100), g.db, 0), 0);
  EXPECT_EQ(matcher.Match(g.PointAt(300, 201), g.db, 1), 1);
  EXPECT_EQ(matcher.Match(g.PointAt(100, 100), g.db, 1), -1);        // dissimilar descriptor
  EXPECT_EQ(matcher.Match(g.PointAt(110, 100), g.db, 0), -1);        // beyond the 2 px radius
  EXPECT_EQ(matcher.Match(Eigen::Vector3d(0, 0, -1), g.db, 0), -1);  // behind the camera
}

TEST_F(LocaliserTest, GuidedMatcherRefusesAnAmbiguousMatch) {
  GuidedScene g;
  // A second keypoint a pixel away, as similar to the point as the first: the ratio test
  // fails.
  g.query.keypoints.conservativeResize(3, 2);
  g.query.keypoints.row(2) << 101, 100;
  g.query.descriptors.conservativeResize(3, 4);
  g.query.descriptors.row(0) << 0.999f, -0.0447f, 0, 0;
  g.query.descriptors.row(2) << 0.999f, 0.0447f, 0, 0;
  const GuidedMatcher matcher(GuidedMatchingOptions(), g.query, g.camera, Rigid3d());
  EXPECT_EQ(matcher.Match(g.PointAt(100.5, 100), g.db, 0), -1);
}

TEST_F(LocaliserTest, GuidedMatcherSurvivesATinyRadiusAndANonFinitePose) {
  // A radius of 1e-7 px made the grid width overflow int (undefined), and projections of a
  // NaN pose were cast to int unchecked.
  GuidedScene g;
  GuidedMatchingOptions options;
  options.radius_px = 1e-7;
  const GuidedMatcher tiny(options, g.query, g.camera, Rigid3d());
  EXPECT_EQ(tiny.Match(g.PointAt(100, 100), g.db, 0), 0);
  for (double bad : {std::numeric_limits<double>::quiet_NaN(), 1e300}) {
    Rigid3d pose;
    pose.translation = Eigen::Vector3d(bad, 0, 1);
    const GuidedMatcher matcher(GuidedMatchingOptions(), g.query, g.camera, pose);
    EXPECT_EQ(matcher.Match(g.PointAt(100, 100), g.db, 0), -1);
  }
}

TEST_F(LocaliserTest, TinyGuidedRadiusStillLocalises) {
  LocaliserOptions options = AirOptionsFor(true, true);
  options.guided.radius_px = 1e-7;
  Localiser localiser(*map_, options);
  const PosedImage& q = queries_->images.front();
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(cv::imread(q.image_path), queries_->cameras[q.camera_id], &r));
  EXPECT_TRUE(r.localised()) << r.message;
  EXPECT_EQ(r.status, LocaliseStatus::kLocalised);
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
  EXPECT_FALSE(r.localised());
  EXPECT_EQ(r.pose.num_correspondences, 0);
}

TEST_F(LocaliserTest, PriorDemotesImagesFarFromThePrediction) {
  LocaliserOptions o = AirOptionsFor(true, true);
  o.prior.max_distance_m = 1.0;
  o.prior.max_angle_deg = 30;
  Localiser localiser(*map_, o);
  const PosedImage& q = queries_->images.front();
  const cv::Mat image = cv::imread(q.image_path);
  const Camera& camera = queries_->cameras[q.camera_id];
  LocaliseResult global, near, far;
  ASSERT_TRUE(localiser.Localise(image, camera, &global));
  LocaliseOverrides overrides;
  overrides.prior = PosePrior{q.cam_from_world, Matrix6d::Identity() * 1e-6};
  ASSERT_TRUE(localiser.Localise(image, camera, overrides, &near));
  EXPECT_TRUE(near.localised()) << near.message;
  // Every image ranked before a demoted one lies inside the gate.
  const Eigen::Vector3d centre = ProjectionCenter(q.cam_from_world);
  const int kept = near.k - std::min(near.k, near.prior_demoted);
  for (int i = 0; i < kept; ++i) {
    const Rigid3d& image_from_world = map_->images[near.retrieved[i]].cam_from_world;
    EXPECT_LE((ProjectionCenter(image_from_world) - centre).norm(), 1.0 + 0.01);
  }
  // A prediction far outside the map demotes every image and leaves the ranking global.
  overrides.prior->cam_from_world.translation += Eigen::Vector3d(1000, 0, 0);
  ASSERT_TRUE(localiser.Localise(image, camera, overrides, &far));
  EXPECT_EQ(far.prior_demoted, map_->NumImages());
  EXPECT_EQ(far.retrieved, global.retrieved);
  EXPECT_EQ(global.prior_demoted, 0);
}

TEST_F(LocaliserTest, CovarianceIsFlaggedValidOnlyWhenComputed) {
  LocaliserOptions with = AirOptionsFor(true, true);
  LocaliserOptions without = with;
  without.refine.compute_covariance = false;
  Localiser a(*map_, with), b(*map_, without);
  const PosedImage& q = queries_->images.front();
  const cv::Mat image = cv::imread(q.image_path);
  const Camera& camera = queries_->cameras[q.camera_id];
  LocaliseResult ra, rb;
  ASSERT_TRUE(a.Localise(image, camera, &ra));
  ASSERT_TRUE(b.Localise(image, camera, &rb));
  ASSERT_TRUE(ra.localised() && rb.localised()) << ra.message << rb.message;
  EXPECT_TRUE(ra.pose.covariance_valid);
  EXPECT_GT(ra.pose.covariance.ldlt().vectorD().minCoeff(), 0);
  EXPECT_FALSE(rb.pose.covariance_valid);
}

TEST_F(LocaliserTest, MapTrustModelRejectsLowScoresAndCalibratesTheCovariance) {
  Map map = *map_;
  const PosedImage& q = queries_->images.front();
  const cv::Mat image = cv::imread(q.image_path);
  const Camera& camera = queries_->cameras[q.camera_id];
  LocaliseResult plain;
  {
    Localiser localiser(map, AirOptionsFor(true, true));
    ASSERT_TRUE(localiser.Localise(image, camera, &plain));
  }
  ASSERT_TRUE(plain.localised()) << plain.message;
  EXPECT_EQ(plain.trust_score, -1);  // no model in the map
  EXPECT_GT(plain.trust.inliers, 0);
  EXPECT_GT(plain.trust.image_coverage, 0);
  EXPECT_GE(plain.trust.supporting_images, 1);

  map.trust.valid = true;
  map.trust.position_floor_m2 = 1e-2;
  map.trust.min_score = 0.4;  // all-zero weights score 0.5
  LocaliseResult accepted, rejected, ignored;
  {
    Localiser localiser(map, AirOptionsFor(true, true));
    ASSERT_TRUE(localiser.Localise(image, camera, &accepted));
  }
  EXPECT_TRUE(accepted.localised()) << accepted.message;
  EXPECT_DOUBLE_EQ(accepted.trust_score, 0.5);
  EXPECT_NEAR(accepted.pose.covariance(3, 3), plain.pose.covariance(3, 3) + 1e-2, 1e-9);
  map.trust.min_score = 0.6;
  {
    Localiser localiser(map, AirOptionsFor(true, true));
    ASSERT_TRUE(localiser.Localise(image, camera, &rejected));
    LocaliserOptions off = AirOptionsFor(true, true);
    off.trust.use_map_model = false;
    Localiser without(map, off);
    ASSERT_TRUE(without.Localise(image, camera, &ignored));
  }
  EXPECT_FALSE(rejected.localised());
  EXPECT_NE(rejected.message.find("in-map score"), std::string::npos) << rejected.message;
  EXPECT_TRUE(ignored.localised());
  EXPECT_DOUBLE_EQ(ignored.trust_score, 0.5);  // scored, not applied
  EXPECT_EQ(ignored.pose.covariance, plain.pose.covariance);
}

TEST_F(LocaliserTest, ATightPriorThatAgreesLocalisesAPoseTheTrustModelRejects) {
  Map map = *map_;
  map.trust.valid = true;
  map.trust.min_score = 0.6;  // all-zero weights score 0.5: every pose is rejected
  const PosedImage& q = queries_->images.front();
  const cv::Mat image = cv::imread(q.image_path);
  const Camera& camera = queries_->cameras[q.camera_id];
  LocaliserOptions options = AirOptionsFor(true, true);
  LocaliseResult plain;
  {
    LocaliserOptions no_model = options;
    no_model.trust.use_map_model = false;
    Localiser localiser(map, no_model);
    ASSERT_TRUE(localiser.Localise(image, camera, &plain));
  }
  ASSERT_TRUE(plain.localised()) << plain.message;
  EXPECT_EQ(plain.prior_mahalanobis2, -1);  // no prior given

  auto localise = [&](const LocaliserOptions& o, const PosePrior& prior) {
    LocaliseOverrides overrides;
    overrides.prior = prior;
    overrides.rerank_by_prior = false;
    Localiser localiser(map, o);
    LocaliseResult r;
    EXPECT_TRUE(localiser.Localise(image, camera, overrides, &r));
    return r;
  };
  PosePrior tight;
  tight.cam_from_world = plain.pose.cam_from_world;
  tight.covariance.diagonal() << 1e-4, 1e-4, 1e-4, 0.01, 0.01, 0.01;  // 0.6 deg, 0.1 m
  const LocaliseResult agreeing = localise(options, tight);
  EXPECT_TRUE(agreeing.localised()) << agreeing.message;
  EXPECT_TRUE(agreeing.prior_supported);
  EXPECT_FALSE(agreeing.prior_used);  // not re-ranked
  EXPECT_DOUBLE_EQ(agreeing.trust_score, 0.5);
  EXPECT_GE(agreeing.prior_mahalanobis2, 0);
  EXPECT_LE(agreeing.prior_mahalanobis2, options.trust.prior_support_max_mahalanobis2);
  EXPECT_EQ(agreeing.pose.cam_from_world.translation, plain.pose.cam_from_world.translation);

  // A prediction 1 m away disagrees; a loose one, or the option off, supports nothing.
  PosePrior far = tight;
  far.cam_from_world.translation += far.cam_from_world.rotation * Eigen::Vector3d(1, 0, 0);
  PosePrior loose = tight;
  loose.covariance.bottomRightCorner<3, 3>() = Eigen::Matrix3d::Identity();  // 1 m
  // Each axis 0.1 m, but correlated: 0.17 m along the diagonal direction.
  PosePrior correlated = tight;
  correlated.covariance.bottomRightCorner<3, 3>() =
      0.01 * (0.1 * Eigen::Matrix3d::Identity() + 0.9 * Eigen::Matrix3d::Ones());
  LocaliserOptions off = options;
  off.trust.prior_support = false;
  for (const auto& [what, r] : {std::pair{"far", localise(options, far)},
                                {"loose", localise(options, loose)},
                                {"correlated", localise(options, correlated)},
                                {"off", localise(off, tight)}}) {
    EXPECT_FALSE(r.localised()) << what;
    EXPECT_FALSE(r.prior_supported) << what;
    EXPECT_NE(r.message.find("in-map score"), std::string::npos) << what << ": " << r.message;
  }
  EXPECT_GT(localise(options, far).prior_mahalanobis2,
            options.trust.prior_support_max_mahalanobis2);

  // A pose with a vast covariance would agree with a prior 0.6 m (6 sigma) away under the
  // sum of the two; under the prior's own covariance it does not.
  Map vague_map = map;
  vague_map.trust.covariance_scale = 1e8;
  PosePrior near = tight;
  near.cam_from_world.translation += near.cam_from_world.rotation * Eigen::Vector3d(0.6, 0, 0);
  LocaliseOverrides overrides;
  overrides.prior = near;
  overrides.rerank_by_prior = false;
  LocaliseResult vague;
  ASSERT_TRUE(Localiser(vague_map, options).Localise(image, camera, overrides, &vague));
  EXPECT_FALSE(vague.localised());
  EXPECT_FALSE(vague.prior_supported);
  EXPECT_NEAR(vague.prior_mahalanobis2, 36, 1.0);
}

TEST_F(LocaliserTest, TheGuidedSearchVerifiesWhatTheInliersMissOfThePredictedView) {
  // Over the scene's queries (which ones leave part of the view unreached depends on the
  // build's floating point): the guided search verifies more of the view than a search
  // that only (nearly) identical descriptors pass, on at least one query.
  int larger = 0;
  for (size_t i = 0; i < queries_->images.size(); ++i) {
    const LocaliseResult searched = LocaliseQuery(*map_, StrictMatching(false), i);
    const LocaliseResult not_searched = LocaliseQuery(*map_, StrictMatching(true), i);
    if (!searched.localised() || !not_searched.localised()) continue;
    larger += searched.trust.verified_view > not_searched.trust.verified_view;
  }
  EXPECT_GT(larger, 0);
}

TEST_F(LocaliserTest, APoseWhosePredictedViewTheMapDoesNotVerifyIsRejected) {
  // No guided finds: part of the predicted view stays unverified on some query.
  Map map = *map_;
  map.trust.valid = true;
  map.trust.min_score = 0.4;  // all-zero weights score 0.5
  size_t i = 0;
  LocaliseResult passed;
  for (; i < queries_->images.size(); ++i) {
    passed = LocaliseQuery(map, StrictMatching(true), i);
    if (passed.localised() && passed.trust.verified_view < 1.0) break;
  }
  ASSERT_LT(i, queries_->images.size()) << "no query with an unverified part of its view";
  map.trust.min_verified_view = 1.0;
  const LocaliseResult refused = LocaliseQuery(map, StrictMatching(true), i);
  EXPECT_FALSE(refused.localised());
  EXPECT_DOUBLE_EQ(refused.trust_score, 0.5);  // the score alone would accept it
  EXPECT_NE(refused.message.find("predicted view"), std::string::npos) << refused.message;
  EXPECT_NE(refused.message.find("in-map score"), std::string::npos) << refused.message;
}

TEST_F(LocaliserTest, PointsSeenFromFarOffTheirMappingViewAreNotPredicted) {
  // With a near-zero angle only the inliers (which matched) stay predicted, so every
  // predicted cell is verified by one; with 180 degrees the missed points count, and on
  // some query part of the view then goes unverified.
  LocaliserOptions narrow = StrictMatching(true), wide = StrictMatching(true);
  narrow.trust.predict_max_angle_deg = 1e-3;
  wide.trust.predict_max_angle_deg = 180;
  int unverified_wide = 0;
  for (size_t i = 0; i < queries_->images.size(); ++i) {
    const LocaliseResult n = LocaliseQuery(*map_, narrow, i);
    const LocaliseResult w = LocaliseQuery(*map_, wide, i);
    if (!n.localised() || !w.localised()) continue;
    EXPECT_DOUBLE_EQ(n.trust.verified_view, 1.0) << i;
    EXPECT_GE(w.trust.verified_view, 0.0);
    unverified_wide += w.trust.verified_view < 1.0;
  }
  EXPECT_GT(unverified_wide, 0);
}

TEST_F(LocaliserTest, ExcludedImagesAreNeverRetrievedAndABadMaskIsAnError) {
  Localiser localiser(*map_, AirOptionsFor(true, true));
  const PosedImage& q = queries_->images.front();
  LocalFeatures features;
  Eigen::VectorXf global;
  std::string error;
  ASSERT_TRUE(localiser.ExtractQuery(cv::imread(q.image_path), &features, &global, &error));
  const Camera& camera = queries_->cameras[q.camera_id];
  LocaliseResult full, masked, bad;
  ASSERT_TRUE(localiser.LocaliseFeatures(features, global, camera, {}, &full));
  ASSERT_FALSE(full.retrieved.empty());
  LocaliseOverrides overrides;
  overrides.excluded_images.assign(map_->NumImages(), false);
  overrides.excluded_images[full.retrieved[0]] = true;
  ASSERT_TRUE(localiser.LocaliseFeatures(features, global, camera, overrides, &masked));
  EXPECT_EQ(std::count(masked.retrieved.begin(), masked.retrieved.end(), full.retrieved[0]), 0);
  overrides.excluded_images.pop_back();
  EXPECT_FALSE(localiser.LocaliseFeatures(features, global, camera, overrides, &bad));
  EXPECT_NE(bad.message.find("exclusion mask"), std::string::npos) << bad.message;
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

TEST(TrustOptions, CheckRejectsBadValues) {
  TrustOptions o;
  EXPECT_NO_THROW(o.Check());
  for (double rate : {0.0, 1.0, -0.5, std::nan("")}) {
    o = TrustOptions();
    o.verify_chance_rate = rate;
    EXPECT_THROW(o.Check(), std::invalid_argument) << rate;
  }
  o = TrustOptions();
  o.plane_tolerance_m = -1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  for (double angle : {0.0, 180.5, std::nan("")}) {
    o = TrustOptions();
    o.predict_max_angle_deg = angle;
    EXPECT_THROW(o.Check(), std::invalid_argument) << angle;
  }
  for (double bad : {0.0, -1.0, std::nan("")}) {
    o = TrustOptions();
    o.prior_support_max_mahalanobis2 = bad;
    EXPECT_THROW(o.Check(), std::invalid_argument) << bad;
    o = TrustOptions();
    o.prior_support_max_sigma_m = bad;
    EXPECT_THROW(o.Check(), std::invalid_argument) << bad;
    o = TrustOptions();
    o.prior_support_max_sigma_deg = bad;
    EXPECT_THROW(o.Check(), std::invalid_argument) << bad;
  }
}

}  // namespace
}  // namespace air_hloc
