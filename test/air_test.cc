#include "air_hloc/retrieval/air.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <vector>

namespace air_hloc {
namespace {

// A database ranking whose top-3 mean is exactly `score` (as float).
std::vector<float> Ranking(float score, int size) {
  std::vector<float> s(size, score - 0.3f);
  for (int i = 0; i < std::min(3, size); ++i) s[i] = score;
  return s;
}

TEST(AirTest, DifficultyBoundaries) {
  AirOptions options;  // gamma 0.4 / 0.6, k 10, alpha 0.5, beta 0.7
  const AirDecision easy = DecideK(options, Ranking(0.8f, 50));
  EXPECT_EQ(easy.difficulty, Difficulty::kEasy);
  EXPECT_EQ(easy.k, 10);
  EXPECT_EQ(easy.k_star, 5);

  const AirDecision medium = DecideK(options, Ranking(0.5f, 50));
  EXPECT_EQ(medium.difficulty, Difficulty::kMedium);
  EXPECT_EQ(medium.k_star, 7);  // ceil(0.7 * 10) is 7, not 8 from 7.000000000000001

  const AirDecision hard = DecideK(options, Ranking(0.2f, 50));
  EXPECT_EQ(hard.difficulty, Difficulty::kHard);
  EXPECT_EQ(hard.k_star, 10);
}

TEST(AirTest, ScoreExactlyAtThresholds) {
  AirOptions options;
  EXPECT_EQ(DecideK(options, Ranking(0.6f, 20)).difficulty, Difficulty::kEasy);
  EXPECT_EQ(DecideK(options, Ranking(0.4f, 20)).difficulty, Difficulty::kMedium);
  // Just below each threshold (well beyond float rounding).
  EXPECT_EQ(DecideK(options, Ranking(0.5999f, 20)).difficulty, Difficulty::kMedium);
  EXPECT_EQ(DecideK(options, Ranking(0.3999f, 20)).difficulty, Difficulty::kHard);
  // 0.9f is 0.89999998 in double: still "equal" to EigenPlaces' gamma_high.
  const AirOptions eigen = AirOptions::EigenPlacesPreset();
  EXPECT_EQ(DecideK(eigen, Ranking(0.9f, 20)).difficulty, Difficulty::kEasy);
  EXPECT_EQ(DecideK(eigen, Ranking(0.7f, 20)).difficulty, Difficulty::kMedium);
}

TEST(AirTest, ScoreIsMeanOfTopN) {
  AirOptions options;
  options.n = 3;
  const std::vector<float> s = {0.9f, 0.5f, 0.3f, 0.0f, 0.0f};
  const AirDecision d = DecideK(options, s);
  EXPECT_NEAR(d.score, (0.9 + 0.5 + 0.3) / 3, 1e-6);
  EXPECT_EQ(d.difficulty, Difficulty::kMedium);
  options.n = 1;
  EXPECT_NEAR(DecideK(options, s).score, 0.9, 1e-6);
  EXPECT_EQ(DecideK(options, s).difficulty, Difficulty::kEasy);
  // n larger than the database averages everything there is.
  options.n = 100;
  EXPECT_NEAR(DecideK(options, s).score, 1.7 / 5, 1e-6);
}

TEST(AirTest, CeilingWhenAlphaKIsNotAnInteger) {
  AirOptions options;
  options.k = 7;
  EXPECT_EQ(DecideK(options, Ranking(0.9f, 50)).k_star, 4);  // ceil(3.5)
  EXPECT_EQ(DecideK(options, Ranking(0.5f, 50)).k_star, 5);  // ceil(4.9)
  options.k = 20;
  options.alpha = 0.3;  // 0.3 * 20 = 6.000000000000001
  options.beta = 0.35;  // 0.35 * 20 = 7 (exactly 6.999999999999999 in double)
  EXPECT_EQ(DecideK(options, Ranking(0.9f, 50)).k_star, 6);
  EXPECT_EQ(DecideK(options, Ranking(0.5f, 50)).k_star, 7);
  options.k = 3;
  options.alpha = 0.1;  // ceil(0.3) = 1
  EXPECT_EQ(DecideK(options, Ranking(0.9f, 50)).k_star, 1);
}

TEST(AirTest, KClampedToDatabaseSize) {
  AirOptions options;
  options.k = 10;
  const AirDecision d = DecideK(options, Ranking(0.9f, 4));
  EXPECT_EQ(d.k, 4);
  EXPECT_EQ(d.k_star, 2);
  options.mode = RetrievalMode::kFixed;
  EXPECT_EQ(DecideK(options, Ranking(0.9f, 4)).k_star, 4);
}

TEST(AirTest, KEqualsOne) {
  AirOptions options;
  options.k = 1;
  for (float score : {0.9f, 0.5f, 0.1f}) {
    const AirDecision d = DecideK(options, Ranking(score, 10));
    EXPECT_EQ(d.k, 1);
    EXPECT_EQ(d.k_star, 1);
  }
}

TEST(AirTest, FixedModeKeepsK) {
  AirOptions options;
  options.mode = RetrievalMode::kFixed;
  for (float score : {0.9f, 0.5f, 0.1f}) {
    const AirDecision d = DecideK(options, Ranking(score, 30));
    EXPECT_EQ(d.k_star, 10);
  }
  // The difficulty is still reported.
  EXPECT_EQ(DecideK(options, Ranking(0.9f, 30)).difficulty, Difficulty::kEasy);
}

TEST(AirTest, EmptyDatabase) {
  const AirDecision d = DecideK(AirOptions(), {});
  EXPECT_EQ(d.k, 0);
  EXPECT_EQ(d.k_star, 0);
  EXPECT_EQ(d.difficulty, Difficulty::kHard);
}

TEST(AirTest, CheckRejectsBadValues) {
  EXPECT_NO_THROW(AirOptions().Check());
  auto bad = [](auto mutate) {
    AirOptions o;
    mutate(&o);
    EXPECT_THROW(o.Check(), std::invalid_argument);
  };
  bad([](AirOptions* o) { o->k = 0; });
  bad([](AirOptions* o) { o->n = 0; });
  bad([](AirOptions* o) { o->alpha = 0; });
  bad([](AirOptions* o) { o->beta = 1.5; });
  bad([](AirOptions* o) { o->alpha = 0.8; });      // > beta
  bad([](AirOptions* o) { o->gamma_low = 0.7; });  // > gamma_high
  bad([](AirOptions* o) { o->gamma_high = 2; });
  bad([](AirOptions* o) { o->gamma_low = -2; });
}

TEST(AirTest, Presets) {
  EXPECT_DOUBLE_EQ(AirOptions::NetVladPreset().gamma_low, 0.4);
  EXPECT_DOUBLE_EQ(AirOptions::NetVladPreset().gamma_high, 0.6);
  EXPECT_DOUBLE_EQ(AirOptions::NetVladAachenPreset().gamma_low, 0.3);
  EXPECT_DOUBLE_EQ(AirOptions::NetVladAachenPreset().gamma_high, 0.5);
  EXPECT_DOUBLE_EQ(AirOptions::EigenPlacesPreset().gamma_low, 0.7);
  EXPECT_DOUBLE_EQ(AirOptions::EigenPlacesPreset().gamma_high, 0.9);
  for (const AirOptions& p : {AirOptions::NetVladPreset(), AirOptions::NetVladAachenPreset(),
                              AirOptions::EigenPlacesPreset()}) {
    EXPECT_DOUBLE_EQ(p.alpha, 0.5);
    EXPECT_DOUBLE_EQ(p.beta, 0.7);
    EXPECT_NO_THROW(p.Check());
  }

  AirOptions options;
  options.k = 20;
  options.mode = RetrievalMode::kFixed;
  ASSERT_TRUE(ApplyAirPreset("eigenplaces", &options));
  EXPECT_DOUBLE_EQ(options.gamma_low, 0.7);
  EXPECT_DOUBLE_EQ(options.gamma_high, 0.9);
  EXPECT_EQ(options.k, 20);  // only the thresholds change
  EXPECT_EQ(options.mode, RetrievalMode::kFixed);
  ASSERT_TRUE(ApplyAirPreset("netvlad_aachen", &options));
  EXPECT_DOUBLE_EQ(options.gamma_high, 0.5);
  ASSERT_TRUE(ApplyAirPreset("netvlad", &options));
  EXPECT_DOUBLE_EQ(options.gamma_high, 0.6);
  EXPECT_FALSE(ApplyAirPreset("bogus", &options));
  EXPECT_DOUBLE_EQ(options.gamma_high, 0.6);
}

TEST(AirTest, Names) {
  EXPECT_EQ(DifficultyName(Difficulty::kEasy), "easy");
  EXPECT_EQ(DifficultyName(Difficulty::kMedium), "medium");
  EXPECT_EQ(DifficultyName(Difficulty::kHard), "hard");
  RetrievalMode mode = RetrievalMode::kAir;
  ASSERT_TRUE(RetrievalModeFromName("fixed", &mode));
  EXPECT_EQ(mode, RetrievalMode::kFixed);
  ASSERT_TRUE(RetrievalModeFromName("air", &mode));
  EXPECT_EQ(mode, RetrievalMode::kAir);
  EXPECT_FALSE(RetrievalModeFromName("AIR!", &mode));
}

}  // namespace
}  // namespace air_hloc
