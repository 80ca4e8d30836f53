#include "air_hloc/pose/pose_confidence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "air_hloc/pose/absolute_pose.h"

namespace air_hloc {
namespace {

constexpr int kDim = 32;

Camera TestCamera() { return Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5); }

Eigen::VectorXf RandomUnit(std::mt19937_64* rng) {
  std::normal_distribution<float> g(0, 1);
  Eigen::VectorXf v(kDim);
  for (int i = 0; i < kDim; ++i) v(i) = g(*rng);
  return v.normalized();
}

// A query that looks at a wall 4 m ahead (the camera at the origin, identity rotation):
// a "picture" of kPicture keypoints with distinct descriptors on the left, and a tiled
// texture of kTiles keypoints whose descriptors are three patterns repeated on the right.
struct Query {
  static constexpr int kPicture = 60;
  static constexpr int kTiles = 150;
  LocalFeatures features;
  std::vector<Eigen::Vector3d> points3d;  // true 3D point of each keypoint
  Rigid3d cam_from_world;                 // identity
};

Query MakeQuery(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> left_x(40, 280), right_x(360, 600), y(40, 440);
  std::normal_distribution<float> jitter(0, 0.02f);
  const Camera camera = TestCamera();
  Query q;
  const int n = Query::kPicture + Query::kTiles;
  q.features.keypoints.resize(n, 2);
  q.features.scales = Eigen::VectorXf::Ones(n);
  q.features.descriptors.resize(n, kDim);
  std::vector<Eigen::VectorXf> tiles = {RandomUnit(&rng), RandomUnit(&rng), RandomUnit(&rng)};
  for (int i = 0; i < n; ++i) {
    const bool picture = i < Query::kPicture;
    const Eigen::Vector2d pixel(picture ? left_x(rng) : right_x(rng), y(rng));
    q.features.keypoints.row(i) = pixel.cast<float>().transpose();
    Eigen::VectorXf d = picture ? RandomUnit(&rng) : tiles[i % 3];
    if (!picture) {
      for (int k = 0; k < kDim; ++k) d(k) += jitter(rng);
    }
    q.features.descriptors.row(i) = d.normalized().transpose();
    q.points3d.push_back(4.0 * camera.ImageToNormalized(pixel).homogeneous());
  }
  return q;
}

struct Correspondences {
  std::vector<Eigen::Vector2d> points2d;
  std::vector<Eigen::Vector3d> points3d;
  std::vector<int> query_idx;

  void Add(const Query& q, int k, const Eigen::Vector3d& offset) {
    points2d.push_back(q.features.keypoints.row(k).transpose().cast<double>());
    points3d.push_back(q.points3d[k] + offset);
    query_idx.push_back(k);
  }
  // Keypoints matched to random 3D points.
  void AddOutliers(const Query& q, int n, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<int> kp(0, q.features.size() - 1);
    std::uniform_real_distribution<double> u(-3, 3), depth(2, 8);
    for (int i = 0; i < n; ++i) {
      const int k = kp(rng);
      points2d.push_back(q.features.keypoints.row(k).transpose().cast<double>());
      points3d.emplace_back(u(rng), u(rng), depth(rng));
      query_idx.push_back(k);
    }
  }
};

// RANSAC's best pose, then the confidence assessment, as the localiser does it.
bool Assess(const PoseConfidenceOptions& options, const Query& q, const Correspondences& c,
            Rigid3d* ransac_pose, int* ransac_inliers, PoseConfidence* out) {
  RansacOptions ransac;
  std::vector<int> inliers;
  if (!EstimateAbsolutePose(ransac, c.points2d, c.points3d, TestCamera(), ransac_pose, &inliers,
                            nullptr))
    return false;
  *ransac_inliers = static_cast<int>(inliers.size());
  std::string error;
  const bool ok =
      AssessPoseConfidence(options, ransac, q.features, c.points2d, c.points3d, c.query_idx,
                           TestCamera(), *ransac_pose, inliers, out, &error);
  EXPECT_TRUE(ok) << error;
  return ok;
}

TEST(DistinctivenessWeightsTest, RepeatsFartherThanTheSeparationCount) {
  LocalFeatures f;
  f.keypoints.resize(4, 2);
  f.keypoints << 10, 10,  // A
      100, 100,           // B: same descriptor as A, far away
      12, 10,             // C: same descriptor, 2 px from A (the same spot)
      300, 300;           // D: its own descriptor
  f.descriptors = DescriptorMatrix::Zero(4, 3);
  f.descriptors(0, 0) = f.descriptors(1, 0) = f.descriptors(2, 0) = 1;
  f.descriptors(3, 1) = 1;
  std::vector<double> w;
  DistinctivenessWeights(f, {0, 1, 3}, 0.85, 8.0, &w);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_DOUBLE_EQ(w[0], 0.5);        // B repeats A; C is too close to count
  EXPECT_DOUBLE_EQ(w[1], 1.0 / 3.0);  // A and C both repeat B
  EXPECT_DOUBLE_EQ(w[2], 1.0);
  // With no separation C counts for A as well.
  DistinctivenessWeights(f, {0}, 0.85, 0.0, &w);
  EXPECT_DOUBLE_EQ(w[0], 1.0 / 3.0);
}

// The tiled texture also matches a copy of itself 3 m to the side, with more
// correspondences than the picture has: RANSAC's best is then wrong, and the assessment
// must publish the picture's (true) pose instead.
TEST(PoseConfidenceTest, DistinctPictureOutweighsMoreNumerousRepeatedTiles) {
  const Query q = MakeQuery(1);
  Correspondences c;
  for (int k = 0; k < Query::kPicture; ++k) c.Add(q, k, Eigen::Vector3d::Zero());
  for (int k = Query::kPicture; k < q.features.size(); ++k) c.Add(q, k, Eigen::Vector3d(3, 0, 0));
  c.AddOutliers(q, 40, 2);
  Rigid3d ransac_pose;
  int ransac_inliers = 0;
  PoseConfidence out;
  ASSERT_TRUE(Assess(PoseConfidenceOptions(), q, c, &ransac_pose, &ransac_inliers, &out));
  // Precondition: by inlier count the tiles' wrong pose wins.
  ASSERT_GT(PositionErrorMeters(q.cam_from_world, ransac_pose), 2.5);
  ASSERT_GE(ransac_inliers, Query::kTiles);

  EXPECT_TRUE(out.confident) << out.reason;
  EXPECT_TRUE(out.chose_runner_up);
  EXPECT_LT(PositionErrorMeters(q.cam_from_world, out.cam_from_world), 0.05);
  EXPECT_LT(RotationErrorDegrees(q.cam_from_world, out.cam_from_world), 0.5);
  EXPECT_GE(static_cast<int>(out.inliers.size()), Query::kPicture);
  EXPECT_GT(out.distinct_support, 50);
  EXPECT_LT(out.runner_up_support, 5);
  EXPECT_EQ(out.runner_up_inliers, ransac_inliers);
  EXPECT_GT(out.confidence, 0.8);
}

// The picture hangs twice, 3 m apart, and the query's picture keypoints match both
// copies: two poses with equal support, neither may be published.
TEST(PoseConfidenceTest, TwoCopiesOfAPictureAreAmbiguous) {
  const Query q = MakeQuery(3);
  Correspondences c;
  for (int k = 0; k < Query::kPicture; ++k) {
    c.Add(q, k, Eigen::Vector3d::Zero());
    c.Add(q, k, Eigen::Vector3d(0, 3, 0));
  }
  c.AddOutliers(q, 30, 4);
  Rigid3d ransac_pose;
  int ransac_inliers = 0;
  PoseConfidence out;
  ASSERT_TRUE(Assess(PoseConfidenceOptions(), q, c, &ransac_pose, &ransac_inliers, &out));
  EXPECT_FALSE(out.confident);
  EXPECT_NE(out.reason.find("ambiguous"), std::string::npos) << out.reason;
  EXPECT_TRUE(out.has_runner_up);
  EXPECT_GT(PositionErrorMeters(out.cam_from_world, out.runner_up_cam_from_world), 2.5);
  EXPECT_GT(out.runner_up_support, 0.7 * out.distinct_support);

  // Without the second pose nothing is ambiguous.
  PoseConfidenceOptions no_second;
  no_second.ambiguity_ratio = 0;
  ASSERT_TRUE(Assess(no_second, q, c, &ransac_pose, &ransac_inliers, &out));
  EXPECT_TRUE(out.confident) << out.reason;
  EXPECT_FALSE(out.has_runner_up);
}

// The picture at the true place and half of it again 3 m away: the second pose has half
// the support, below the ambiguity ratio, so only the confidence floor can reject it.
TEST(PoseConfidenceTest, ConfidenceFloorRejectsAPoseWithAStrongRunnerUp) {
  const Query q = MakeQuery(4);
  Correspondences c;
  for (int k = 0; k < Query::kPicture; ++k) {
    c.Add(q, k, Eigen::Vector3d::Zero());
    if (k % 2 == 0) c.Add(q, k, Eigen::Vector3d(0, 3, 0));
  }
  c.AddOutliers(q, 30, 4);
  Rigid3d ransac_pose;
  int ransac_inliers = 0;
  PoseConfidence out;
  ASSERT_TRUE(Assess(PoseConfidenceOptions(), q, c, &ransac_pose, &ransac_inliers, &out));
  ASSERT_TRUE(out.has_runner_up);
  EXPECT_TRUE(out.confident) << out.reason;  // confidence ~0.65 passes the 0.5 default
  EXPECT_GT(out.confidence, 0.5);
  EXPECT_LT(out.confidence, 0.75);

  PoseConfidenceOptions strict;
  strict.min_confidence = 0.75;
  ASSERT_TRUE(Assess(strict, q, c, &ransac_pose, &ransac_inliers, &out));
  EXPECT_FALSE(out.confident);
  EXPECT_NE(out.reason.find("low confidence"), std::string::npos) << out.reason;

  strict.min_confidence = 1.0;
  EXPECT_THROW(strict.Check(), std::invalid_argument);
}

// Only the tiles are matched (correctly): 150 inliers but three distinct patterns, too
// little to trust; the same pose from the distinct picture is confident.
TEST(PoseConfidenceTest, PoseOnRepeatedTextureAloneIsNotConfident) {
  const Query q = MakeQuery(5);
  Correspondences tiles;
  for (int k = Query::kPicture; k < q.features.size(); ++k)
    tiles.Add(q, k, Eigen::Vector3d::Zero());
  Rigid3d ransac_pose;
  int ransac_inliers = 0;
  PoseConfidence out;
  ASSERT_TRUE(Assess(PoseConfidenceOptions(), q, tiles, &ransac_pose, &ransac_inliers, &out));
  ASSERT_GE(ransac_inliers, Query::kTiles - 5);
  EXPECT_FALSE(out.confident);
  EXPECT_NE(out.reason.find("distinctive support"), std::string::npos) << out.reason;
  EXPECT_LT(out.distinct_support, 4);
  EXPECT_EQ(out.confidence, 0);

  PoseConfidenceOptions off;
  off.min_distinct_support = 0;
  ASSERT_TRUE(Assess(off, q, tiles, &ransac_pose, &ransac_inliers, &out));
  EXPECT_TRUE(out.confident) << out.reason;

  Correspondences picture;
  for (int k = 0; k < Query::kPicture; ++k) picture.Add(q, k, Eigen::Vector3d::Zero());
  picture.AddOutliers(q, 20, 6);
  ASSERT_TRUE(Assess(PoseConfidenceOptions(), q, picture, &ransac_pose, &ransac_inliers, &out));
  EXPECT_TRUE(out.confident) << out.reason;
  EXPECT_GT(out.distinct_support, 50);
  EXPECT_LT(PositionErrorMeters(q.cam_from_world, out.cam_from_world), 0.05);
}

TEST(PoseConfidenceTest, BadInputFailsWithAMessage) {
  const Query q = MakeQuery(7);
  Correspondences c;
  for (int k = 0; k < Query::kPicture; ++k) c.Add(q, k, Eigen::Vector3d::Zero());
  std::vector<int> inliers(c.points2d.size());
  for (size_t i = 0; i < inliers.size(); ++i) inliers[i] = static_cast<int>(i);
  const PoseConfidenceOptions options;
  const RansacOptions ransac;
  PoseConfidence out;
  std::string error;

  std::vector<int> bad_idx = c.query_idx;
  bad_idx[3] = q.features.size();
  EXPECT_FALSE(AssessPoseConfidence(options, ransac, q.features, c.points2d, c.points3d, bad_idx,
                                    TestCamera(), q.cam_from_world, inliers, &out, &error));
  EXPECT_NE(error.find("out of range"), std::string::npos) << error;

  std::vector<int> bad_inliers = {static_cast<int>(c.points2d.size())};
  EXPECT_FALSE(AssessPoseConfidence(options, ransac, q.features, c.points2d, c.points3d,
                                    c.query_idx, TestCamera(), q.cam_from_world, bad_inliers, &out,
                                    &error));
  EXPECT_NE(error.find("inlier index"), std::string::npos) << error;

  std::vector<Eigen::Vector3d> short3d(c.points3d.begin(), c.points3d.end() - 1);
  EXPECT_FALSE(AssessPoseConfidence(options, ransac, q.features, c.points2d, short3d, c.query_idx,
                                    TestCamera(), q.cam_from_world, inliers, &out, &error));
  EXPECT_NE(error.find("size"), std::string::npos) << error;

  PoseConfidenceOptions bad = options;
  bad.ambiguity_ratio = 1.5;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = options;
  bad.min_distinct_support = -1;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

TEST(PoseConfidenceTest, NoSupportIsNeverConfidentEvenWithTheFloorsOff) {
  // min_distinct_support = 0 and no inliers made the confidence 0 / 0 = NaN, which passed
  // the "confidence < min_confidence" test.
  const Query q = MakeQuery(7);
  Correspondences c;
  for (int k = 0; k < Query::kPicture; ++k) c.Add(q, k, Eigen::Vector3d::Zero());
  const RansacOptions ransac;
  for (double min_confidence : {0.5, 0.0}) {
    PoseConfidenceOptions options;
    options.min_distinct_support = 0;
    options.ambiguity_ratio = 0;
    options.min_confidence = min_confidence;
    PoseConfidence out;
    std::string error;
    ASSERT_TRUE(AssessPoseConfidence(options, ransac, q.features, c.points2d, c.points3d,
                                     c.query_idx, TestCamera(), q.cam_from_world, {}, &out, &error))
        << error;
    EXPECT_FALSE(out.confident) << "min_confidence " << min_confidence;
    EXPECT_TRUE(std::isfinite(out.confidence));
    EXPECT_EQ(out.confidence, 0.0);
    EXPECT_FALSE(out.reason.empty());
  }
}

TEST(PoseConfidenceTest, CheckRejectsNonFiniteOptions) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (double PoseConfidenceOptions::*field :
       {&PoseConfidenceOptions::distinct_similarity, &PoseConfidenceOptions::min_separation_px,
        &PoseConfidenceOptions::min_distinct_support, &PoseConfidenceOptions::ambiguity_ratio,
        &PoseConfidenceOptions::ambiguity_min_distance, &PoseConfidenceOptions::ambiguity_min_angle,
        &PoseConfidenceOptions::min_confidence}) {
    for (double bad : {nan, inf}) {
      PoseConfidenceOptions options;
      options.*field = bad;
      EXPECT_THROW(options.Check(), std::invalid_argument) << bad;
    }
  }
}

}  // namespace
}  // namespace air_hloc
