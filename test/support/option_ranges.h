// Checks that an option registry's ranges are what a Check() enforces: for each finite
// bound, the bound itself passes (or fails, when open) and a value just beyond it fails.
// Options that Check() ties to a partner (gamma_low <= gamma_high) move the partner along,
// so that only the range is probed.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

#include "air_hloc/options/option_registry.h"

namespace air_hloc {
namespace testing {

// A fresh set of options bound to a fresh registry; Check() throws std::invalid_argument.
class RangeProbe {
 public:
  virtual ~RangeProbe() = default;
  virtual OptionRegistry* registry() = 0;
  virtual void Check() const = 0;
};

// The localiser options that LocaliserOptions::Check() ties together, and the one whose
// struct type is wider than the registry's (a uint64_t seed the int stops at 0).
inline const std::map<std::string, std::string>& LocaliserRangePartners() {
  static const std::map<std::string, std::string> partners = {
      {"gamma_low", "gamma_high"},
      {"gamma_high", "gamma_low"},
      {"alpha", "beta"},
      {"beta", "alpha"},
      {"ransac_max_iterations", "ransac_min_iterations"}};
  return partners;
}
inline const std::set<std::string>& LocaliserRangeExempt() {
  static const std::set<std::string> exempt = {"ransac_seed"};
  return exempt;
}

// Returns the number of ranged entries probed.
inline int ExpectRangesAgreeWithCheck(const std::function<std::unique_ptr<RangeProbe>()>& make,
                                      const std::map<std::string, std::string>& partner,
                                      const std::set<std::string>& exempt) {
  auto throws = [&](const std::string& name, double value) {
    const std::unique_ptr<RangeProbe> probe = make();
    auto store = [](const OptionEntry& entry, double v) {
      std::string error;
      const OptionValue typed = entry.IsInt() ? OptionValue(static_cast<int>(v)) : OptionValue(v);
      EXPECT_TRUE(entry.set(typed, &error)) << entry.name << ": " << error;
    };
    store(*probe->registry()->Find(name), value);
    if (partner.count(name)) store(*probe->registry()->Find(partner.at(name)), value);
    try {
      probe->Check();
    } catch (const std::invalid_argument&) {
      return true;
    }
    return false;
  };
  int ranged = 0;
  const std::unique_ptr<RangeProbe> defaults = make();
  for (const OptionEntry& e : defaults->registry()->entries()) {
    if (!e.range.IsBounded() || exempt.count(e.name)) continue;
    ++ranged;
    SCOPED_TRACE(e.name + " " + e.range.Text());
    const double step = e.IsInt() ? 1.0 : 1e-6;
    if (std::isfinite(e.range.min)) {
      EXPECT_EQ(throws(e.name, e.range.min), e.range.min_open);
      EXPECT_TRUE(throws(e.name, e.range.min - step));
    }
    if (std::isfinite(e.range.max)) {
      EXPECT_EQ(throws(e.name, e.range.max), e.range.max_open);
      EXPECT_TRUE(throws(e.name, e.range.max + step));
    }
    const double value =
        e.IsInt() ? std::get<int>(e.default_value) : std::get<double>(e.default_value);
    EXPECT_TRUE(e.range.Contains(value)) << "the default is outside its own range";
  }
  return ranged;
}

}  // namespace testing
}  // namespace air_hloc
