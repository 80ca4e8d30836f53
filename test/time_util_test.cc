#include "air_hloc/ros/time_util.h"

#include <gtest/gtest.h>

#include <limits>

namespace air_hloc {
namespace {

const ros::Time kLast(4294967295u, 999999999u);  // the largest ros::Time

TEST(TimeUtil, SecondsBetweenStampsFarApartDoesNotThrow) {
  // ros::Time's own difference throws beyond 2^31 s: one garbage stamp killed the node.
  EXPECT_THROW((kLast - ros::Time(1, 0)).toSec(), std::runtime_error);
  EXPECT_NEAR(SecondsBetween(kLast, ros::Time(1, 0)), 4294967294.999999999, 1e-6);
  EXPECT_NEAR(SecondsBetween(ros::Time(1, 0), kLast), -4294967294.999999999, 1e-6);
  EXPECT_DOUBLE_EQ(SecondsBetween(ros::Time(10, 500000000), ros::Time(9, 0)), 1.5);
  EXPECT_DOUBLE_EQ(SecondsBetween(ros::Time(9, 0), ros::Time(9, 1)), -1e-9);
}

TEST(TimeUtil, AddSecondsSaturates) {
  EXPECT_EQ(AddSeconds(ros::Time(100), 0.1), ros::Time(100, 100000000));
  EXPECT_EQ(AddSeconds(ros::Time(1700000000, 5), 1e-9), ros::Time(1700000000, 6));
  EXPECT_EQ(AddSeconds(kLast - ros::Duration(5), 10), kLast);
  EXPECT_EQ(AddSeconds(ros::Time(5), -10), ros::Time());
  EXPECT_EQ(AddSeconds(ros::Time(5), std::numeric_limits<double>::infinity()), kLast);
  EXPECT_EQ(AddSeconds(ros::Time(5), -std::numeric_limits<double>::infinity()), ros::Time());
  EXPECT_EQ(AddSeconds(ros::Time(5), std::numeric_limits<double>::quiet_NaN()), ros::Time(5));
  EXPECT_EQ(AddSeconds(ros::Time(5), 1e300), kLast);
}

TEST(TimeUtil, JitterIsNotAClockJump) {
  const ros::Time newest(1000, 0);
  EXPECT_FALSE(IsClockJumpBack(ros::Time(), ros::Time(5), 1.0));          // nothing seen yet
  EXPECT_FALSE(IsClockJumpBack(newest, ros::Time(999, 999999999), 1.0));  // 1 ns back
  EXPECT_FALSE(IsClockJumpBack(newest, ros::Time(999, 500000000), 1.0));
  EXPECT_FALSE(IsClockJumpBack(newest, ros::Time(1001), 1.0));  // forward
  EXPECT_TRUE(IsClockJumpBack(newest, ros::Time(998), 1.0));
  EXPECT_TRUE(IsClockJumpBack(kLast, ros::Time(1), 1.0));
}

}  // namespace
}  // namespace air_hloc
