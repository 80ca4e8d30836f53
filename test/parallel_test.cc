#include "air_hloc/util/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <new>
#include <stdexcept>

namespace air_hloc {
namespace {

TEST(ParallelFor, VisitsEveryIndexOnce) {
  std::vector<std::atomic<int>> hits(100);
  ParallelFor(100, 4, [&](int i) { ++hits[i]; });
  for (const auto& h : hits) EXPECT_EQ(h.load(), 1);
}

TEST(ParallelFor, ExceptionOnAPoolThreadReachesTheCaller) {
  // Index 0 goes to the first thread to start; throwing from every index but one makes
  // sure a pool thread (not only the caller's) throws.
  std::atomic<int> ran(0);
  EXPECT_THROW(ParallelFor(64, 4,
                           [&](int i) {
                             ++ran;
                             if (i != 63) throw std::runtime_error("index " + std::to_string(i));
                           }),
               std::runtime_error);
  EXPECT_GT(ran.load(), 0);
}

TEST(ParallelFor, BadAllocOnAPoolThreadKeepsItsType) {
  EXPECT_THROW(ParallelFor(16, 3, [](int) { throw std::bad_alloc(); }), std::bad_alloc);
}

TEST(ParallelFor, StopsHandingOutWorkAfterAnException) {
  std::atomic<int> ran(0);
  EXPECT_THROW(ParallelFor(100000, 2,
                           [&](int) {
                             ++ran;
                             throw std::invalid_argument("dimension mismatch");
                           }),
               std::invalid_argument);
  EXPECT_LT(ran.load(), 100000);
}

TEST(ParallelFor, SingleThreadStillThrows) {
  EXPECT_THROW(ParallelFor(3, 1, [](int) { throw std::runtime_error("x"); }), std::runtime_error);
}

}  // namespace
}  // namespace air_hloc
