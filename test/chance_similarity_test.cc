// The chance similarity of a map's descriptors: the floor a guided find must pass to count
// as evidence of the predicted view.
#include "air_hloc/map/chance_similarity.h"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

namespace air_hloc {
namespace {

// Images of `per_image` keypoints, each observing its own 3D point, with the given unit
// descriptors (one row per observation, image after image).
Map MapWith(const DescriptorMatrix& descriptors, int per_image) {
  Map map;
  const int n = static_cast<int>(descriptors.rows());
  for (int first = 0; first < n; first += per_image) {
    const int size = std::min(per_image, n - first);
    MapImage image;
    image.features.keypoints = KeypointMatrix::Zero(size, 2);
    image.features.scales = Eigen::VectorXf::Ones(size);
    image.features.descriptors = descriptors.middleRows(first, size);
    for (int j = 0; j < size; ++j) {
      image.point3d_ids.push_back(static_cast<int64_t>(map.points3d.size()));
      map.points3d.push_back(MapPoint());
    }
    map.images.push_back(image);
  }
  return map;
}

DescriptorMatrix RandomUnit(int rows, int dims, bool non_negative) {
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0, 1);
  DescriptorMatrix d(rows, dims);
  for (int i = 0; i < rows; ++i)
    for (int k = 0; k < dims; ++k) d(i, k) = non_negative ? std::abs(g(rng)) : g(rng);
  d.rowwise().normalize();
  return d;
}

TEST(ChanceSimilarity, IsTheTailOfTheSimilarityOfDifferentPoints) {
  // Zero-mean random unit vectors in 64 dimensions: similarities about N(0, 1/64), so 1 %
  // of them pass about 2.33 / 8 = 0.29.
  const Map centred = MapWith(RandomUnit(2000, 64, false), 100);
  EXPECT_NEAR(ChanceSimilarity(centred, 0.01), 2.33 / 8, 0.04);
  EXPECT_NEAR(ChanceSimilarity(centred, 0.5), 0.0, 0.03);
  // Non-negative descriptors, as SIFT's are, are alike by chance far more often.
  const Map positive = MapWith(RandomUnit(2000, 64, true), 100);
  EXPECT_GT(ChanceSimilarity(positive, 0.01), 0.7);
  // The same map always gives the same value.
  EXPECT_EQ(ChanceSimilarity(positive, 0.01), ChanceSimilarity(positive, 0.01));
}

TEST(ChanceSimilarity, ObservationsOfOnePointAreNotChancePairs) {
  // Every observation of one point has the same descriptor; two points are orthogonal.
  DescriptorMatrix d = DescriptorMatrix::Zero(40, 8);
  for (int i = 0; i < 40; ++i) d(i, i < 20 ? 0 : 1) = 1;
  Map map = MapWith(d, 10);
  for (MapImage& image : map.images)
    for (int j = 0; j < static_cast<int>(image.point3d_ids.size()); ++j)
      image.point3d_ids[j] = image.features.descriptors(j, 0) > 0 ? 0 : 1;
  EXPECT_DOUBLE_EQ(ChanceSimilarity(map, 0.01), 0.0);
}

TEST(ChanceSimilarity, AMapWithoutTwoPointsGivesOneAndBadArgumentsThrow) {
  Map empty;
  EXPECT_DOUBLE_EQ(ChanceSimilarity(empty, 0.01), 1.0);
  const Map one = MapWith(RandomUnit(1, 8, false), 1);
  EXPECT_DOUBLE_EQ(ChanceSimilarity(one, 0.01), 1.0);
  const Map map = MapWith(RandomUnit(100, 8, false), 10);
  EXPECT_THROW(ChanceSimilarity(map, 0.0), std::invalid_argument);
  EXPECT_THROW(ChanceSimilarity(map, 1.0), std::invalid_argument);
  EXPECT_THROW(ChanceSimilarity(map, 0.01, 0), std::invalid_argument);
  EXPECT_THROW(ChanceSimilarity(map, 0.01, 100, 0), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
