#include "air_hloc/features/matcher.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <tuple>

namespace air_hloc {
namespace {

// Rows from a list of (unnormalised) vectors, L2-normalised.
DescriptorMatrix Rows(std::initializer_list<std::initializer_list<float>> rows) {
  const int d = int(rows.begin()->size());
  DescriptorMatrix m(rows.size(), d);
  int i = 0;
  for (const auto& r : rows) {
    int j = 0;
    for (float v : r) m(i, j++) = v;
    ++i;
  }
  m.rowwise().normalize();
  return m;
}

MatcherOptions NoFilters() {
  MatcherOptions o;
  o.ratio = 1.0;
  o.mutual = false;
  return o;
}

TEST(MatcherTest, MatchesPermutation) {
  const DescriptorMatrix q = Rows({{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}});
  const DescriptorMatrix d = Rows({{0, 0, 1, 0}, {1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 0, 1}});
  std::vector<FeatureMatch> m;
  MatchDescriptors(MatcherOptions(), q, d, &m);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].query_idx, 0);
  EXPECT_EQ(m[0].db_idx, 1);
  EXPECT_EQ(m[1].db_idx, 2);
  EXPECT_EQ(m[2].db_idx, 0);
  for (const FeatureMatch& f : m) EXPECT_NEAR(f.similarity, 1.f, 1e-6);
}

TEST(MatcherTest, MutualCheck) {
  // Both queries' nearest db descriptor is d0, but d0's nearest query is q1.
  const DescriptorMatrix q = Rows({{1, 0.5, 0}, {1, 0.1, 0}});
  const DescriptorMatrix d = Rows({{1, 0, 0}, {0, 0, 1}});
  std::vector<FeatureMatch> m;
  MatcherOptions options = NoFilters();
  options.mutual = true;
  MatchDescriptors(options, q, d, &m);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].query_idx, 1);
  EXPECT_EQ(m[0].db_idx, 0);

  options.mutual = false;
  MatchDescriptors(options, q, d, &m);
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].db_idx, 0);
  EXPECT_EQ(m[1].db_idx, 0);
}

TEST(MatcherTest, RatioTestOnDistances) {
  // q at angle 0; d0 at angle a, d1 at angle b: unit-vector distances 2 sin(a/2), 2 sin(b/2).
  const double a = 0.30, b = 0.36;
  const double ratio = std::sin(a / 2) / std::sin(b / 2);  // about 0.834
  const DescriptorMatrix q = Rows({{1, 0}});
  const DescriptorMatrix d =
      Rows({{float(std::cos(a)), float(std::sin(a))}, {float(std::cos(b)), float(-std::sin(b))}});
  std::vector<FeatureMatch> m;
  MatcherOptions options;
  options.ratio = ratio - 0.01;
  MatchDescriptors(options, q, d, &m);
  EXPECT_TRUE(m.empty());
  options.ratio = ratio + 0.01;
  MatchDescriptors(options, q, d, &m);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].db_idx, 0);
  EXPECT_NEAR(m[0].similarity, std::cos(a), 1e-6);
  options.ratio = 1.0;  // disabled
  MatchDescriptors(options, q, d, &m);
  EXPECT_EQ(m.size(), 1u);
}

TEST(MatcherTest, MaxDistance) {
  const double a = 0.5;  // distance 2 sin(0.25) = 0.4948
  const DescriptorMatrix q = Rows({{1, 0}});
  const DescriptorMatrix d = Rows({{float(std::cos(a)), float(std::sin(a))}});
  std::vector<FeatureMatch> m;
  MatcherOptions options;
  options.max_distance = 0.49;
  MatchDescriptors(options, q, d, &m);
  EXPECT_TRUE(m.empty());
  options.max_distance = 0.50;
  MatchDescriptors(options, q, d, &m);
  EXPECT_EQ(m.size(), 1u);  // a single db descriptor: no second neighbour, ratio passes
}

TEST(MatcherTest, EmptyInputsAndBadShapes) {
  std::vector<FeatureMatch> m = {{1, 2, 0.5f}};
  MatchDescriptors(MatcherOptions(), DescriptorMatrix(0, 128), DescriptorMatrix::Ones(5, 128), &m);
  EXPECT_TRUE(m.empty());
  m = {{1, 2, 0.5f}};
  MatchDescriptors(MatcherOptions(), DescriptorMatrix::Ones(5, 128), DescriptorMatrix(0, 128), &m);
  EXPECT_TRUE(m.empty());
  EXPECT_THROW(MatchDescriptors(MatcherOptions(), DescriptorMatrix::Ones(2, 64),
                                DescriptorMatrix::Ones(2, 128), &m),
               std::invalid_argument);
}

TEST(MatcherTest, CheckRejectsBadValues) {
  EXPECT_NO_THROW(MatcherOptions().Check());
  MatcherOptions o;
  o.ratio = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o.ratio = 1.2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = MatcherOptions();
  o.max_distance = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o.max_distance = 2.5;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

// Brute-force reference in double precision.
std::vector<std::tuple<int, int>> Reference(const MatcherOptions& o, const DescriptorMatrix& q,
                                            const DescriptorMatrix& d) {
  const Eigen::MatrixXd s = q.cast<double>() * d.cast<double>().transpose();
  std::vector<std::tuple<int, int>> out;
  for (int i = 0; i < s.rows(); ++i) {
    Eigen::Index j;
    const double best = s.row(i).maxCoeff(&j);
    double second = -1e9;
    for (int c = 0; c < s.cols(); ++c)
      if (c != j) second = std::max(second, s(i, c));
    Eigen::Index back;
    s.col(j).maxCoeff(&back);
    if (o.mutual && back != i) continue;
    const double d1 = std::sqrt(std::max(0.0, 2 - 2 * best));
    const double d2 = std::sqrt(std::max(0.0, 2 - 2 * second));
    if (d1 > o.max_distance) continue;
    if (s.cols() > 1 && o.ratio < 1 && d1 > o.ratio * d2) continue;
    out.emplace_back(i, int(j));
  }
  return out;
}

TEST(MatcherTest, AgreesWithBruteForce) {
  // Sizes that are not multiples of the SIMD width; db rows are noisy copies of some
  // query rows plus distractors so that all filters are exercised.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0, 1);
  std::normal_distribution<float> noise(0, 0.08f);
  for (auto [nq, nd, dim] : {std::tuple{301, 187, 128}, {17, 45, 32}, {5, 3, 8}, {64, 64, 16}}) {
    DescriptorMatrix q(nq, dim), d(nd, dim);
    for (int i = 0; i < nq; ++i)
      for (int c = 0; c < dim; ++c) q(i, c) = u(rng) * u(rng);
    for (int j = 0; j < nd; ++j) {
      const int src = int(rng() % nq);
      for (int c = 0; c < dim; ++c)
        d(j, c) = (j % 3 == 0) ? u(rng) * u(rng) : std::max(0.f, q(src, c) + noise(rng));
    }
    q.rowwise().normalize();
    d.rowwise().normalize();
    for (bool mutual : {true, false}) {
      for (double ratio : {0.8, 0.95, 1.0}) {
        MatcherOptions o;
        o.mutual = mutual;
        o.ratio = ratio;
        std::vector<FeatureMatch> m;
        MatchDescriptors(o, q, d, &m);
        const auto expected = Reference(o, q, d);
        ASSERT_EQ(m.size(), expected.size()) << nq << "x" << nd << " ratio " << ratio;
        for (size_t k = 0; k < m.size(); ++k) {
          EXPECT_EQ(m[k].query_idx, std::get<0>(expected[k]));
          EXPECT_EQ(m[k].db_idx, std::get<1>(expected[k]));
          EXPECT_NEAR(m[k].similarity, q.row(m[k].query_idx).dot(d.row(m[k].db_idx)), 1e-5);
        }
        if (mutual && ratio == 0.8) {
          EXPECT_GT(m.size(), 0u);
        }
      }
    }
  }
}

TEST(MatcherTest, BlasThreads) {
  SetMatcherBlasThreads(1);
  EXPECT_EQ(MatcherBlasThreads(), 1);
  SetMatcherBlasThreads(0);
  EXPECT_GE(MatcherBlasThreads(), 1);
  SetMatcherBlasThreads(1);
}

}  // namespace
}  // namespace air_hloc
