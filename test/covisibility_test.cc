// Covisibility clustering: the clusters of matched images, and the pose kept per cluster
// on a synthetic query that sees one copy of a picture hanging in two places.
#include "air_hloc/localise/covisibility.h"

#include <gtest/gtest.h>

#include <random>

#include "air_hloc/localise/pose_from_pairs.h"

namespace air_hloc {
namespace {

constexpr int kPicture = 60;                 // keypoints on the picture (both copies look alike)
constexpr int kSurroundings = 40;            // keypoints around copy A, seen by A's images only
const Eigen::Vector3d kCopyOffset(8, 0, 0);  // copy B hangs 8 m from copy A

Camera TestCamera() { return Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5); }

// The world: the query camera at the origin looking along +z. Picture A on the plane z = 4,
// its surroundings at 3.5-6 m; picture B is A moved by kCopyOffset, with surroundings of its
// own. Map images A1 and A2 see picture A and half of its surroundings each; B1 and B2 see
// picture B and surroundings the query does not see.
struct Scene {
  Map map;
  LocalFeatures query;
  std::vector<PairMatches> pairs;  // ranked A1, B1, A2, B2
};

MapImage ImageOf(const std::vector<int64_t>& ids) {
  MapImage image;
  image.features.keypoints = KeypointMatrix::Zero(static_cast<int>(ids.size()), 2);
  image.point3d_ids = ids;
  return image;
}

Scene MakeScene(int surroundings) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> noise(0, 0.3);
  Scene s;
  s.map.cameras.push_back(TestCamera());
  std::vector<Eigen::Vector3d> picture, around;
  for (int i = 0; i < kPicture; ++i) picture.emplace_back(-1.5 + 1.4 * u(rng), -1 + 2 * u(rng), 4);
  for (int i = 0; i < surroundings; ++i)
    around.emplace_back(0.3 + 1.7 * u(rng), -1.2 + 2.4 * u(rng), 3.5 + 2.5 * u(rng));
  // Point ids: picture A, A's surroundings, picture B, B's surroundings.
  for (const auto& p : picture) s.map.points3d.push_back({p});
  for (const auto& p : around) s.map.points3d.push_back({p});
  for (const auto& p : picture) s.map.points3d.push_back({p + kCopyOffset});
  for (int i = 0; i < 40; ++i) s.map.points3d.push_back({Eigen::Vector3d(9 + u(rng), 0, 5)});
  const int64_t b0 = kPicture + surroundings, bs0 = b0 + kPicture;
  const Camera camera = TestCamera();
  const int n = kPicture + surroundings;
  s.query.keypoints.resize(n, 2);
  s.query.scales = Eigen::VectorXf::Ones(n);
  s.query.descriptors = DescriptorMatrix::Random(n, 16);
  s.query.descriptors.rowwise().normalize();
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d& p = i < kPicture ? picture[i] : around[i - kPicture];
    const Eigen::Vector2d uv =
        camera.NormalizedToImage(p.hnormalized()) + Eigen::Vector2d(noise(rng), noise(rng));
    s.query.keypoints.row(i) = uv.cast<float>().transpose();
  }
  // Each map image's keypoint j observes ids[j]; the query's keypoint q matches the keypoint
  // of the image that observes the point q sees (its copy, in B's images).
  auto pair_for = [&](int image, const std::vector<int64_t>& ids, int around_first,
                      int around_count) {
    s.map.images.push_back(ImageOf(ids));
    PairMatches pm;
    pm.image_idx = image;
    for (int q = 0; q < kPicture; ++q) pm.matches.push_back({q, q, 0.9f});
    for (int k = 0; k < around_count; ++k)
      pm.matches.push_back({kPicture + around_first + k, kPicture + k, 0.9f});
    return pm;
  };
  auto ids = [](int64_t first, int count, int64_t first2, int count2) {
    std::vector<int64_t> v;
    for (int i = 0; i < count; ++i) v.push_back(first + i);
    for (int i = 0; i < count2; ++i) v.push_back(first2 + i);
    return v;
  };
  const int half = surroundings / 2;
  s.pairs.push_back(pair_for(0, ids(0, kPicture, kPicture, half), 0, half));
  s.pairs.push_back(pair_for(1, ids(b0, kPicture, bs0, 20), 0, 0));
  s.pairs.push_back(pair_for(2, ids(0, kPicture, kPicture + half, half), half, half));
  s.pairs.push_back(pair_for(3, ids(b0, kPicture, bs0 + 20, 20), 0, 0));
  return s;
}

LocaliserOptions Options(bool clustering) {
  LocaliserOptions o;
  o.covisibility.enabled = clustering;
  o.ransac.max_error = 4;
  return o;
}

TEST(CovisibilityTest, ClustersSeparateTheCopiesOfARepeatedPicture) {
  const Scene s = MakeScene(kSurroundings);
  const std::vector<std::vector<int>> clusters = CovisibilityClusters(s.map, s.pairs, 1);
  ASSERT_EQ(clusters.size(), 2u);
  EXPECT_EQ(clusters[0], (std::vector<int>{0, 2}));  // A1, A2
  EXPECT_EQ(clusters[1], (std::vector<int>{1, 3}));  // B1, B2
  // A1 and A2 share the 60 picture points: a bar of 61 splits them.
  EXPECT_EQ(CovisibilityClusters(s.map, s.pairs, 60).size(), 2u);
  EXPECT_EQ(CovisibilityClusters(s.map, s.pairs, 61).size(), 4u);
}

TEST(CovisibilityTest, KeepsTheClusterOfTheSeenCopyAndWeighsTheOtherAsRunnerUp) {
  const Scene s = MakeScene(kSurroundings);
  PoseAttempt clustered;
  EstimatePoseFromPairs(Options(true), s.map, s.query, TestCamera(), s.pairs, &clustered);
  ASSERT_TRUE(clustered.success) << clustered.message;
  EXPECT_LT(ProjectionCenter(clustered.pose.cam_from_world).norm(), 0.05);
  // All of A's correspondences, none of B's; B's cluster pose (the picture alone, 8 m away)
  // is the runner-up.
  EXPECT_EQ(clustered.pose.num_correspondences, kPicture + kSurroundings);
  EXPECT_NEAR(clustered.pose.runner_up_support, kPicture, 3);
  EXPECT_NEAR(clustered.pose.confidence,
              clustered.pose.distinct_support /
                  (clustered.pose.distinct_support + clustered.pose.runner_up_support + 4),
              1e-9);
  // Pooled, the same pose from all 160 correspondences.
  PoseAttempt pooled;
  EstimatePoseFromPairs(Options(false), s.map, s.query, TestCamera(), s.pairs, &pooled);
  ASSERT_TRUE(pooled.success) << pooled.message;
  EXPECT_EQ(pooled.pose.num_correspondences, 2 * kPicture + kSurroundings);
  EXPECT_LT(ProjectionCenter(pooled.pose.cam_from_world).norm(), 0.05);
}

// When little besides the picture is seen, the other copy's cluster makes the pose
// ambiguous, and the message says where the competitor came from.
TEST(CovisibilityTest, ADominantPictureMakesTheClusterPosesAmbiguous) {
  const Scene s = MakeScene(16);
  PoseAttempt clustered;
  EstimatePoseFromPairs(Options(true), s.map, s.query, TestCamera(), s.pairs, &clustered);
  EXPECT_FALSE(clustered.success);
  EXPECT_NE(clustered.message.find("another covisibility cluster"), std::string::npos)
      << clustered.message;
}

TEST(CovisibilityTest, ClustersThatAgreeDoNotCompete) {
  PoseConfidenceOptions options;
  std::vector<PoseAttempt> attempts(3);
  for (int i = 0; i < 3; ++i) {
    attempts[i].success = true;
    attempts[i].pose.num_inliers = 50 + 10 * i;
    attempts[i].pose.distinct_support = 50 + 10 * i;
    attempts[i].pose.confidence = 0.9;
    attempts[i].pose.cam_from_world.translation = Eigen::Vector3d(0.01 * i, 0, 0);
  }
  attempts[0].pose.cam_from_world.translation = Eigen::Vector3d(3, 0, 0);  // elsewhere
  attempts[0].pose.num_inliers = 10;  // too few inliers to compete
  EXPECT_EQ(ChooseClusterPose(options, &attempts), 2);
  EXPECT_TRUE(attempts[2].success);
  EXPECT_EQ(attempts[2].pose.runner_up_support, 0);
  EXPECT_NEAR(attempts[2].pose.confidence, 70.0 / 74.0, 1e-9);
  // With enough inliers the pose elsewhere competes: 50 / 70 >= 0.7 is ambiguous.
  attempts[0].pose.num_inliers = 50;
  EXPECT_EQ(ChooseClusterPose(options, &attempts), 2);
  EXPECT_FALSE(attempts[2].success);
  EXPECT_EQ(attempts[2].pose.runner_up_support, 50);
}

}  // namespace
}  // namespace air_hloc
