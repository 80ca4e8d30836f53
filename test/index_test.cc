#include "air_hloc/retrieval/index.h"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

namespace air_hloc {
namespace {

TEST(IndexTest, RanksByCosineDescending) {
  std::mt19937 rng(3);
  std::normal_distribution<float> g;
  DescriptorMatrix db(40, 16);
  for (int i = 0; i < db.rows(); ++i)
    for (int j = 0; j < db.cols(); ++j) db(i, j) = g(rng);
  db.rowwise().normalize();
  Eigen::VectorXf query = db.row(17).transpose() + 0.1f * Eigen::VectorXf::Ones(16);
  query.normalize();

  const std::vector<RetrievalHit> hits = RetrieveAll(db, query);
  ASSERT_EQ(hits.size(), 40u);
  EXPECT_EQ(hits[0].image_idx, 17);
  std::vector<bool> seen(40, false);
  for (size_t r = 0; r < hits.size(); ++r) {
    EXPECT_NEAR(hits[r].similarity, db.row(hits[r].image_idx).dot(query), 1e-5);
    if (r > 0) {
      EXPECT_GE(hits[r - 1].similarity, hits[r].similarity);
    }
    seen[hits[r].image_idx] = true;
  }
  for (bool s : seen) EXPECT_TRUE(s);
}

TEST(IndexTest, TiesBrokenByIndex) {
  DescriptorMatrix db(5, 2);
  db << 0, 1, 1, 0, 0, 1, 1, 0, 1, 0;
  const Eigen::Vector2f query(1, 0);
  const std::vector<RetrievalHit> hits = RetrieveAll(db, query);
  ASSERT_EQ(hits.size(), 5u);
  const int expected[] = {1, 3, 4, 0, 2};
  for (int r = 0; r < 5; ++r) EXPECT_EQ(hits[r].image_idx, expected[r]);
}

TEST(IndexTest, EmptyDatabaseAndBadDimension) {
  EXPECT_TRUE(RetrieveAll(DescriptorMatrix(0, 8), Eigen::VectorXf::Ones(8)).empty());
  DescriptorMatrix db = DescriptorMatrix::Ones(3, 8);
  EXPECT_THROW(RetrieveAll(db, Eigen::VectorXf::Ones(7)), std::invalid_argument);
}

}  // namespace
}  // namespace air_hloc
