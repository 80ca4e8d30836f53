#include "air_hloc/eval/calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/eval/trust_calibration.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/util/file_util.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

// An observation whose pose is reliable (accurate) exactly for the k' in reliable_from..k
// where reliable_from[...] is given per class: reliable at k' >= first_reliable_k.
PseudoQueryObservation MakeObservation(double score, int k, int first_reliable_k) {
  PseudoQueryObservation obs;
  obs.name = "seq-01/frame-" + std::to_string(static_cast<int>(score * 1000)) + ".color.jpg";
  obs.score = score;
  for (int kp = 1; kp <= k; ++kp) {
    PseudoQueryOutcome o;
    if (kp >= first_reliable_k) {
      o.localised = true;
      o.position_m = 0.05;
      o.rotation_deg = 0.5;
      o.inliers = 200;
    }
    obs.outcomes.push_back(o);
  }
  return obs;
}

// Lowest score at or above a bound among the observations (the expected threshold).
double LowestScoreAtLeast(const std::vector<PseudoQueryObservation>& obs, double bound) {
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& o : obs)
    if (o.score >= bound) lowest = std::min(lowest, o.score);
  return lowest;
}

// Monotone data: the higher S, the fewer images a pseudo-query needs. Scores 0.005..0.995.
std::vector<PseudoQueryObservation> MonotoneData(const CalibrationOptions& options,
                                                 double easy_from, double medium_from,
                                                 double hard_from, int k_easy, int k_medium) {
  std::vector<PseudoQueryObservation> obs;
  for (int i = 0; i < 100; ++i) {
    const double s = (i + 0.5) / 100.0;
    int first = options.k + 1;  // never reliable
    if (s >= easy_from) {
      first = k_easy;
    } else if (s >= medium_from) {
      first = k_medium;
    } else if (s >= hard_from) {
      first = options.k;
    }
    obs.push_back(MakeObservation(s, options.k, first));
  }
  return obs;
}

TEST(CalibrationTest, ClassKStarsFollowDecideK) {
  CalibrationOptions options;  // k = 10, alpha 0.5, beta 0.7
  std::vector<PseudoQueryObservation> obs = MonotoneData(options, 0.7, 0.45, 0.1, 5, 7);
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_EQ(result.k_easy, static_cast<int>(std::ceil(options.alpha * options.k)));
  EXPECT_EQ(result.k_medium, 7);  // 0.7 * 10 must not round up to 8
}

TEST(CalibrationTest, MonotoneDataGivesTheBoundaries) {
  CalibrationOptions options;
  options.tolerance = 0;
  const double easy_from = 0.7, medium_from = 0.45, hard_from = 0.1;
  const int k_easy = 5, k_medium = 7;
  std::vector<PseudoQueryObservation> obs =
      MonotoneData(options, easy_from, medium_from, hard_from, k_easy, k_medium);
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_TRUE(result.thresholds.valid);
  EXPECT_FALSE(result.fallback);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_high, LowestScoreAtLeast(obs, easy_from));
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_low, LowestScoreAtLeast(obs, medium_from));
  EXPECT_EQ(result.num_easy, 30);
  EXPECT_EQ(result.num_medium, 25);
  EXPECT_EQ(result.num_hard, 45);
  EXPECT_DOUBLE_EQ(result.mean_pairs, (30.0 * 5 + 25.0 * 7 + 45.0 * 10) / 100.0);
  // Nothing is lost against full k.
  EXPECT_DOUBLE_EQ(result.reliable_rate_air, result.reliable_rate_full);
  EXPECT_DOUBLE_EQ(result.easy_rate_increase, 0.0);
  EXPECT_DOUBLE_EQ(result.medium_rate_increase, 0.0);
}

TEST(CalibrationTest, ShuffledInputGivesTheSameThresholds) {
  CalibrationOptions options;
  options.tolerance = 0;
  std::vector<PseudoQueryObservation> obs = MonotoneData(options, 0.6, 0.3, 0.0, 5, 7);
  CalibrationResult sorted_result, shuffled_result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &sorted_result, &error)) << error;
  std::vector<PseudoQueryObservation> shuffled;
  for (int i = 0; i < 100; ++i) shuffled.push_back(obs[(i * 37) % 100]);
  ASSERT_TRUE(CalibrateThresholds(options, shuffled, &shuffled_result, &error)) << error;
  EXPECT_DOUBLE_EQ(sorted_result.thresholds.gamma_low, shuffled_result.thresholds.gamma_low);
  EXPECT_DOUBLE_EQ(sorted_result.thresholds.gamma_high, shuffled_result.thresholds.gamma_high);
}

TEST(CalibrationTest, ToleranceAbsorbsIsolatedRegressions) {
  CalibrationOptions options;
  std::vector<PseudoQueryObservation> obs = MonotoneData(options, 0.7, 0.45, 0.1, 5, 7);
  // One high-score pseudo-query needs all k images: with no tolerance it pushes gamma_high
  // above itself; a tolerance of one pseudo-query in 30 absorbs it.
  const int odd = 80;  // score 0.805
  obs[odd] = MakeObservation(obs[odd].score, options.k, options.k);
  CalibrationResult strict, tolerant;
  std::string error;
  options.tolerance = 0;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &strict, &error)) << error;
  EXPECT_GT(strict.thresholds.gamma_high, obs[odd].score);
  EXPECT_DOUBLE_EQ(strict.easy_rate_increase, 0.0);
  options.tolerance = 1.0 / 29.0;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &tolerant, &error)) << error;
  EXPECT_LT(tolerant.thresholds.gamma_high, obs[odd].score);
  EXPECT_LE(tolerant.easy_rate_increase, options.tolerance);
  EXPECT_GT(tolerant.easy_rate_increase, 0.0);
  EXPECT_LT(tolerant.mean_pairs, strict.mean_pairs);
}

TEST(CalibrationTest, TiedScoresStayInOneClass) {
  CalibrationOptions options;
  options.tolerance = 0;
  std::vector<PseudoQueryObservation> obs;
  // Ten reliable at k_easy, then two with the same score: one fine, one needing all k.
  for (int i = 0; i < 10; ++i) obs.push_back(MakeObservation(0.9 - 0.01 * i, 10, 5));
  obs.push_back(MakeObservation(0.5, 10, 5));
  obs.push_back(MakeObservation(0.5, 10, 10));
  for (int i = 0; i < 10; ++i) obs.push_back(MakeObservation(0.4 - 0.01 * i, 10, 10));
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  // gamma_high cannot split the tie at 0.5: easy stops at the ten above it.
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_high, obs[9].score);
  EXPECT_EQ(result.num_easy, 10);
}

TEST(CalibrationTest, AllEasyPutsEverythingObservedInEasy) {
  CalibrationOptions options;
  std::vector<PseudoQueryObservation> obs;
  for (int i = 0; i < 40; ++i) obs.push_back(MakeObservation(0.2 + 0.01 * i, 10, 1));
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_TRUE(result.thresholds.valid);
  EXPECT_FALSE(result.fallback);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_high, obs.front().score);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_low, obs.front().score);
  EXPECT_EQ(result.num_easy, 40);
  EXPECT_DOUBLE_EQ(result.mean_pairs, result.k_easy);
}

TEST(CalibrationTest, AllFailFallsBack) {
  CalibrationOptions options;
  options.fallback_gamma_low = 0.3;
  options.fallback_gamma_high = 0.5;
  std::vector<PseudoQueryObservation> obs;
  for (int i = 0; i < 40; ++i) obs.push_back(MakeObservation(0.2 + 0.01 * i, 10, 11));
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_TRUE(result.thresholds.valid);
  EXPECT_TRUE(result.fallback);
  EXPECT_FALSE(result.reason.empty());
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_low, 0.3);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_high, 0.5);
  EXPECT_DOUBLE_EQ(result.reliable_rate_full, 0.0);
}

TEST(CalibrationTest, FewReliableFallsBack) {
  CalibrationOptions options;
  options.min_reliable = 5;
  std::vector<PseudoQueryObservation> obs;
  for (int i = 0; i < 40; ++i) obs.push_back(MakeObservation(0.2 + 0.01 * i, 10, i < 4 ? 1 : 11));
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_TRUE(result.fallback);
  obs[10] = MakeObservation(obs[10].score, 10, 1);  // the fifth reliable one
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_FALSE(result.fallback);
}

TEST(CalibrationTest, ReducingKAlwaysHurtsKeepsEveryQueryHard) {
  CalibrationOptions options;
  options.tolerance = 0;
  std::vector<PseudoQueryObservation> obs;
  for (int i = 0; i < 40; ++i) obs.push_back(MakeObservation(0.2 + 0.01 * i, 10, 10));
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_TRUE(result.thresholds.valid);
  EXPECT_FALSE(result.fallback);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_high, 1.0);
  EXPECT_DOUBLE_EQ(result.thresholds.gamma_low, 1.0);
  EXPECT_EQ(result.num_hard, 40);
  EXPECT_DOUBLE_EQ(result.mean_pairs, options.k);
}

TEST(CalibrationTest, ThresholdsAreUsableAirOptions) {
  CalibrationOptions options;
  std::vector<PseudoQueryObservation> obs = MonotoneData(options, 0.7, 0.45, 0.1, 5, 7);
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  AirOptions air;
  air.gamma_low = result.thresholds.gamma_low;
  air.gamma_high = result.thresholds.gamma_high;
  EXPECT_NO_THROW(air.Check());
  // The lowest easy pseudo-query is classified easy by DecideK with these thresholds.
  air.n = 1;
  const AirDecision d = DecideK(air, {static_cast<float>(result.thresholds.gamma_high)});
  EXPECT_EQ(d.difficulty, Difficulty::kEasy);
}

TEST(CalibrationTest, ShortOutcomeListsStandForLargerK) {
  // A tiny database: two outcomes only, reliable from k' = 1: counts as reliable at k.
  CalibrationOptions options;
  options.min_reliable = 1;
  std::vector<PseudoQueryObservation> obs = {MakeObservation(0.5, 2, 1)};
  CalibrationResult result;
  std::string error;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &result, &error)) << error;
  EXPECT_DOUBLE_EQ(result.reliable_rate_full, 1.0);
  EXPECT_EQ(result.num_easy, 1);
}

TEST(CalibrationTest, BadInputFails) {
  CalibrationOptions options;
  CalibrationResult result;
  std::string error;
  EXPECT_FALSE(CalibrateThresholds(options, {}, &result, &error));
  EXPECT_FALSE(error.empty());
  std::vector<PseudoQueryObservation> obs = {MakeObservation(0.5, 10, 1)};
  obs[0].score = std::numeric_limits<double>::quiet_NaN();
  error.clear();
  EXPECT_FALSE(CalibrateThresholds(options, obs, &result, &error));
  EXPECT_NE(error.find(obs[0].name), std::string::npos);
  options.alpha = 0.9;
  options.beta = 0.5;
  obs[0].score = 0.5;
  EXPECT_FALSE(CalibrateThresholds(options, obs, &result, &error));
  EXPECT_THROW(options.Check(), std::invalid_argument);
  PseudoQueryOptions pq;
  pq.exclude_radii = {-1.0};
  EXPECT_THROW(pq.Check(), std::invalid_argument);
}

TEST(CalibrationTest, ObservationsCsvRoundTrip) {
  CalibrationOptions options;
  std::vector<PseudoQueryObservation> obs = MonotoneData(options, 0.7, 0.45, 0.1, 5, 7);
  obs[3].name = "seq-01/odd, \"name\".color.jpg";  // needs quoting
  obs[4].outcomes.resize(3);                       // a short list
  const std::string dir = testing::MakeTempDir("air_hloc_calibration_");
  ASSERT_FALSE(dir.empty());
  const std::string path = dir + "/obs.csv";
  std::string error;
  ASSERT_TRUE(WriteObservationsCsv(path, obs, &error)) << error;
  std::vector<PseudoQueryObservation> read;
  ASSERT_TRUE(ReadObservationsCsv(path, &read, &error)) << error;
  ASSERT_EQ(read.size(), obs.size());
  for (size_t i = 0; i < obs.size(); ++i) {
    EXPECT_EQ(read[i].name, obs[i].name);
    EXPECT_NEAR(read[i].score, obs[i].score, 1e-6);
    ASSERT_EQ(read[i].outcomes.size(), obs[i].outcomes.size()) << i;
    for (size_t j = 0; j < obs[i].outcomes.size(); ++j) {
      EXPECT_EQ(read[i].outcomes[j].localised, obs[i].outcomes[j].localised);
      EXPECT_EQ(read[i].outcomes[j].inliers, obs[i].outcomes[j].inliers);
      EXPECT_EQ(std::isinf(read[i].outcomes[j].position_m),
                std::isinf(obs[i].outcomes[j].position_m));
    }
  }
  CalibrationResult a, b;
  ASSERT_TRUE(CalibrateThresholds(options, obs, &a, &error)) << error;
  ASSERT_TRUE(CalibrateThresholds(options, read, &b, &error)) << error;
  EXPECT_NEAR(a.thresholds.gamma_high, b.thresholds.gamma_high, 1e-6);

  // Malformed files fail with the file and line.
  ASSERT_TRUE(WriteFileAtomically(path,
                                  "name,score,k,localised,position_m,rotation_deg,"
                                  "inliers\nseq-01/a.jpg,0.5,2,1,0.1,0.1,30\n",
                                  &error));
  EXPECT_FALSE(ReadObservationsCsv(path, &read, &error));
  EXPECT_NE(error.find(path + ":2"), std::string::npos) << error;
  ASSERT_TRUE(WriteFileAtomically(path, "a,b\n", &error));
  EXPECT_FALSE(ReadObservationsCsv(path, &read, &error));
}

TEST(CalibrationTest, ParseFrameName) {
  std::string seq;
  int frame = -1;
  ASSERT_TRUE(ParseFrameName("seq-03/frame-000123.color.jpg", &seq, &frame));
  EXPECT_EQ(seq, "seq-03");
  EXPECT_EQ(frame, 123);
  EXPECT_FALSE(ParseFrameName("frame-000123.color.jpg", &seq, &frame));
  EXPECT_FALSE(ParseFrameName("seq-03/image-000123.jpg", &seq, &frame));
  EXPECT_FALSE(ParseFrameName("seq-03/frame-.color.jpg", &seq, &frame));
}

Map LineMap() {
  // Two sequences of 20 frames each, cameras 0.1 m apart along x; sequence 2 is offset
  // 2 m in y.
  Map map;
  for (int s = 0; s < 2; ++s) {
    for (int f = 0; f < 20; ++f) {
      MapImage im;
      char name[64];
      std::snprintf(name, sizeof(name), "seq-0%d/frame-%06d.color.jpg", s + 1, f);
      im.name = name;
      const Eigen::Vector3d centre(0.1 * f, 2.0 * s, 0);
      im.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -centre);
      map.images.push_back(im);
    }
  }
  return map;
}

TEST(CalibrationTest, SelectPseudoQueriesSpreadsDistinctImages) {
  const Map map = LineMap();
  const std::vector<int> ids = SelectPseudoQueries(map, 7);
  ASSERT_EQ(ids.size(), 7u);
  for (size_t i = 1; i < ids.size(); ++i) EXPECT_GT(ids[i], ids[i - 1]);
  EXPECT_GE(ids.front(), 0);
  EXPECT_LT(ids.back(), map.NumImages());
  EXPECT_GE(ids.back(), map.NumImages() - map.NumImages() / 7);  // reaches the end
  EXPECT_EQ(SelectPseudoQueries(map, 1000).size(), static_cast<size_t>(map.NumImages()));
}

TEST(CalibrationTest, ExcludedImagesCoverNeighboursAndRadius) {
  const Map map = LineMap();
  const int q = 10;  // seq-01 frame 10 at x = 1.0
  std::vector<bool> ex = ExcludedImages(map, q, 2, 0);
  int count = 0;
  for (int i = 0; i < map.NumImages(); ++i) count += ex[i];
  EXPECT_EQ(count, 5);  // frames 8..12 of seq-01
  EXPECT_TRUE(ex[8] && ex[12] && !ex[7] && !ex[13]);
  EXPECT_FALSE(ex[20 + 10]);  // same frame number, other sequence
  ex = ExcludedImages(map, q, 0, 0.35);
  EXPECT_TRUE(ex[q] && ex[7] && ex[13]);
  EXPECT_FALSE(ex[6] || ex[14]);
  EXPECT_FALSE(ex[20 + 10]);  // 2 m away
  ex = ExcludedImages(map, q, 0, 2.05);
  EXPECT_TRUE(ex[20 + 10]);
}

TEST(CalibrationTest, ImagesSharingViewpointAreNearAndLookTheSameWay) {
  Map map = LineMap();
  const int q = 10;  // seq-01 frame 10 at x = 1.0, looking along +z as every camera does
  // Frame 11 turned 90 degrees about y, frame 12 by 30: only the first looks another way.
  const auto turned = [&](int i, double deg) {
    const Eigen::Vector3d centre = ProjectionCenter(map.images[i].cam_from_world);
    const Eigen::Quaterniond r(Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()));
    map.images[i].cam_from_world = Rigid3d(r, -(r * centre));
  };
  turned(11, 90);
  turned(12, 30);
  std::vector<bool> v = ImagesSharingViewpoint(map, q, 0.35, 45);
  EXPECT_TRUE(v[q] && v[7] && v[9] && v[12] && v[13]);
  EXPECT_FALSE(v[11]);          // near, but looking sideways
  EXPECT_FALSE(v[6] || v[14]);  // looking the same way, but too far
  EXPECT_FALSE(v[20 + 10]);     // 2 m away
  v = ImagesSharingViewpoint(map, q, 2.05, 45);
  EXPECT_TRUE(v[20 + 10]);
  v = ImagesSharingViewpoint(map, q, 0.35, 20);
  EXPECT_FALSE(v[12]);  // 30 degrees off
  EXPECT_TRUE(ImagesSharingViewpoint(map, -1, 1, 45) == std::vector<bool>(map.NumImages()));

  TrustCalibrationOptions options;
  options.other_view_radius_m = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.other_view_radius_m = 2;
  options.other_view_max_angle_deg = 181;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.other_view_max_angle_deg = 45;
  EXPECT_NO_THROW(options.Check());
  EXPECT_STREQ(PseudoQueryKindName(PseudoQueryKind::kOtherView), "other_view");
}

// The whole pseudo-query path on a generated scene: the filtered ranking never contains
// an excluded image, and a pseudo-query close to the map is localised accurately.
TEST(CalibrationTest, ObservePseudoQueryOnGeneratedScene) {
  // Smaller than testing::SmallScene(): only the mapping images are used here.
  SceneGeneratorOptions scene = testing::SmallSceneOptions();
  scene.db_frames_per_sequence = 16;
  scene.query_frames_per_sequence = 2;
  const std::string root = testing::MakeTempDir("air_hloc_calibration_scene_");
  std::string error;
  ASSERT_FALSE(root.empty());
  ASSERT_TRUE(GenerateScene(scene, root, &error)) << error;
  PosedImageSet set;
  ASSERT_TRUE(ReadSevenScenes(root, Split::kTrain, &set, &error)) << error;
  MapBuilderOptions build;
  build.num_threads = 1;
  Map map;
  ASSERT_TRUE(BuildMap(build, set, &map, &error)) << error;
  LocaliserOptions loc_options;
  loc_options.num_threads = 1;
  const Localiser localiser(map, loc_options);

  const int k = 5;
  const int q = map.NumImages() / 4;
  const std::vector<bool> excluded = ExcludedImages(map, q, 2, 0);
  PseudoQueryObservation obs;
  ASSERT_TRUE(ObservePseudoQuery(localiser, q, excluded, k, &obs, &error)) << error;
  EXPECT_EQ(obs.name, map.images[q].name);
  ASSERT_EQ(obs.outcomes.size(), static_cast<size_t>(k));
  ASSERT_EQ(obs.retrieved.size(), static_cast<size_t>(k));
  for (int id : obs.retrieved) EXPECT_FALSE(excluded[id]) << id;
  EXPECT_TRUE(std::isfinite(obs.score));
  CalibrationOptions cal;
  EXPECT_TRUE(IsReliable(cal, obs.outcomes.back()))
      << obs.outcomes.back().position_m << " m, " << obs.outcomes.back().rotation_deg << " deg";

  EXPECT_FALSE(ObservePseudoQuery(localiser, map.NumImages(), excluded, k, &obs, &error));
  EXPECT_FALSE(ObservePseudoQuery(localiser, q, std::vector<bool>(3), k, &obs, &error));

  // A composite: q's keypoints inside one rectangle, the foreign image's outside it, every
  // keypoint from one of the two; whatever it localises to, it is a composite sample.
  const int foreign = 3 * map.NumImages() / 4;
  const double area = 0.25;
  const LocalFeatures composite = MakeCompositeFeatures(map, q, foreign, area, 11);
  LocalFeatures piece, rest;
  map.CopyFeatures(q, &piece);
  map.CopyFeatures(foreign, &rest);
  ASSERT_GT(composite.size(), 0);
  int from_piece = 0, from_rest = 0;
  for (int i = 0; i < composite.size(); ++i) {
    bool in_piece = false, in_rest = false;
    for (int j = 0; j < piece.size() && !in_piece; ++j)
      in_piece = piece.keypoints.row(j) == composite.keypoints.row(i) &&
                 piece.descriptors.row(j) == composite.descriptors.row(i);
    for (int j = 0; j < rest.size() && !in_rest; ++j)
      in_rest = rest.keypoints.row(j) == composite.keypoints.row(i) &&
                rest.descriptors.row(j) == composite.descriptors.row(i);
    EXPECT_TRUE(in_piece || in_rest) << i;
    from_piece += in_piece;
    from_rest += in_rest;
  }
  EXPECT_GT(from_piece, 0);
  EXPECT_GT(from_rest, from_piece);  // the piece is a quarter of the image
  EXPECT_LT(from_piece, piece.size() / 2);
  // The same seed draws the same rectangle.
  EXPECT_EQ(MakeCompositeFeatures(map, q, foreign, area, 11).keypoints, composite.keypoints);
  TrustSample sample;
  ASSERT_TRUE(ObserveCompositeSample(localiser, q, foreign, area, 11, excluded, &sample, &error))
      << error;
  EXPECT_EQ(sample.kind, PseudoQueryKind::kComposite);
  EXPECT_EQ(sample.name, map.images[q].name);
  EXPECT_FALSE(
      ObserveCompositeSample(localiser, q, map.NumImages(), area, 11, excluded, &sample, &error));
  EXPECT_NE(error.find("out of range"), std::string::npos) << error;

  // A crop (no foreign image): only q's own keypoints, a subset of them, and a held-out
  // crop of half the image still localises near q's stored pose (a positive).
  const LocalFeatures crop = MakeCompositeFeatures(map, q, -1, 0.5, 11);
  ASSERT_GT(crop.size(), 0);
  EXPECT_LT(crop.size(), piece.size());
  for (int i = 0; i < crop.size(); ++i) {
    bool found = false;
    for (int j = 0; j < piece.size() && !found; ++j)
      found = piece.keypoints.row(j) == crop.keypoints.row(i) &&
              piece.descriptors.row(j) == crop.descriptors.row(i);
    EXPECT_TRUE(found) << i;
  }
  ASSERT_TRUE(ObserveCompositeSample(localiser, q, -1, 0.5, 11, excluded, &sample, &error))
      << error;
  EXPECT_EQ(sample.kind, PseudoQueryKind::kCropped);
  ASSERT_TRUE(sample.localised);
  EXPECT_LT(sample.position_m, 0.25);
  EXPECT_LT(sample.rotation_deg, 2.0);
  TrustCalibrationOptions bad_crop;
  bad_crop.crop_min_area = 0.8;
  bad_crop.crop_max_area = 0.6;
  EXPECT_THROW(bad_crop.Check(), std::invalid_argument);

  // From pixels: q's own image, its features extracted afresh, held out, localises near its
  // stored pose; a degraded copy is a degraded sample; no pixels is an error.
  const cv::Mat pixels = cv::imread(root + "/" + map.images[q].name, cv::IMREAD_COLOR);
  ASSERT_FALSE(pixels.empty()) << map.images[q].name;
  ASSERT_TRUE(ObserveImageSample(localiser, q, pixels, excluded, PseudoQueryKind::kHeldOut, &sample,
                                 &error))
      << error;
  ASSERT_TRUE(sample.localised);
  EXPECT_LT(sample.position_m, 0.25);
  EXPECT_EQ(sample.name, map.images[q].name);
  const cv::Mat dark = DegradeImage(pixels, Degradation::kLowLight, DegradationOptions(), 5);
  ASSERT_TRUE(
      ObserveImageSample(localiser, q, dark, excluded, PseudoQueryKind::kDegraded, &sample, &error))
      << error;
  EXPECT_EQ(sample.kind, PseudoQueryKind::kDegraded);
  EXPECT_FALSE(ObserveImageSample(localiser, q, cv::Mat(), excluded, PseudoQueryKind::kDegraded,
                                  &sample, &error));
  EXPECT_NE(error.find("empty image"), std::string::npos) << error;
  EXPECT_FALSE(ObserveImageSample(localiser, map.NumImages(), pixels, excluded,
                                  PseudoQueryKind::kDegraded, &sample, &error));
  TrustCalibrationOptions bad_degradation;
  bad_degradation.degradation.dark_min_gain = 0;
  EXPECT_THROW(bad_degradation.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
