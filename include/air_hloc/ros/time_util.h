// Stamp arithmetic that cannot throw. ros::Time and ros::Duration throw std::runtime_error
// once a result leaves their 32-bit seconds, and stamps come from other nodes: a driver's
// garbage stamp must not end the node from inside a callback or a timer.
#pragma once

#include <ros/time.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace air_hloc {

// later - earlier in seconds (negative when later is before earlier), exact to the
// nanosecond: the difference of two ros::Time values always fits an int64 of nanoseconds.
inline double SecondsBetween(const ros::Time& later, const ros::Time& earlier) {
  const int64_t ns = static_cast<int64_t>(later.toNSec()) - static_cast<int64_t>(earlier.toNSec());
  return static_cast<double>(ns) * 1e-9;
}

// t + seconds, saturated to ros::Time's range [0, 2^32 s); NaN adds nothing.
inline ros::Time AddSeconds(const ros::Time& t, double seconds) {
  constexpr int64_t kMaxNs = 4294967295LL * 1000000000LL + 999999999LL;
  // Beyond +-4.5e9 s every result saturates; the bound keeps the int64 sum from overflowing.
  const double s = std::isnan(seconds) ? 0.0 : std::max(-4.5e9, std::min(4.5e9, seconds));
  const int64_t ns = static_cast<int64_t>(t.toNSec()) + std::llround(s * 1e9);
  ros::Time out;
  out.fromNSec(static_cast<uint64_t>(std::max<int64_t>(0, std::min(kMaxNs, ns))));
  return out;
}

// Whether an image stamp is a jump of the clock back (a looping bag, a restarted camera)
// rather than jitter: more than threshold_s before the newest stamp seen.
inline bool IsClockJumpBack(const ros::Time& newest, const ros::Time& stamp, double threshold_s) {
  return !newest.isZero() && SecondsBetween(newest, stamp) > threshold_s;
}

}  // namespace air_hloc
