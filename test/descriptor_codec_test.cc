// The float16 codec on its own: its SIMD paths (F16C, NEON) against Eigen::half. Small on
// purpose, so that scripts/check_aarch64.sh --smoke can cross-build it with the matcher.
#include "air_hloc/map/descriptor_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace air_hloc {
namespace {

TEST(DescriptorCodecTest, HalfConversionsMatchEigen) {
  // Every half value, through the vectorised path (long runs) and its tail (odd length).
  std::vector<uint16_t> all(65536 + 7);
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<uint16_t>(i);
  std::vector<float> floats(all.size());
  HalfToFloat(all.data(), all.size(), floats.data());
  for (size_t i = 0; i < all.size(); ++i) {
    const float expected = static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(all[i]));
    if (std::isnan(expected)) {
      EXPECT_TRUE(std::isnan(floats[i])) << i;
    } else {
      EXPECT_EQ(Eigen::numext::bit_cast<uint32_t>(floats[i]),
                Eigen::numext::bit_cast<uint32_t>(expected))
          << i;
    }
  }
  // Round to nearest even: random values, halfway cases, subnormals, overflow.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uniform(-70000.0f, 70000.0f);
  std::vector<float> in;
  for (int i = 0; i < 4000; ++i) in.push_back(uniform(rng) / std::pow(10.0f, i % 9));
  for (uint16_t h : {uint16_t{0x3c00}, uint16_t{0x0001}, uint16_t{0x03ff}, uint16_t{0x7bff}}) {
    const float f = static_cast<float>(Eigen::numext::bit_cast<Eigen::half>(h));
    in.push_back(std::nextafter(f, 1e9f));
    in.push_back(f * (1 + 1.0f / 2048));  // halfway to the next half
  }
  in.push_back(1e-9f);
  in.push_back(-0.0f);
  std::vector<uint16_t> halves(in.size());
  FloatToHalf(in.data(), in.size(), halves.data());
  for (size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(halves[i], Eigen::numext::bit_cast<uint16_t>(Eigen::half(in[i]))) << in[i];
  }
}

}  // namespace
}  // namespace air_hloc
