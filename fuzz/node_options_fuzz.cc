// The node's parameter parsing: a parameter dictionary built from the fuzz bytes (keys
// mostly the node's own, values of every XmlRpc type, numbers including NaN, infinities
// and extremes, nested lists and dictionaries). Parsing fails with a message or succeeds;
// Check() accepts or throws std::invalid_argument; nothing else may escape.
#include <fuzzer/FuzzedDataProvider.h>
#include <ros/duration.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "air_hloc/ros/node_options.h"
#include "fuzz_util.h"

namespace {

XmlRpc::XmlRpcValue MakeValue(FuzzedDataProvider* in, int depth) {
  static const double kSpecial[] = {std::numeric_limits<double>::quiet_NaN(),
                                    std::numeric_limits<double>::infinity(),
                                    -std::numeric_limits<double>::infinity(),
                                    std::numeric_limits<double>::max(),
                                    std::numeric_limits<double>::lowest(),
                                    std::numeric_limits<double>::denorm_min(),
                                    -0.0,
                                    4294967296.0,
                                    2147483648.0,
                                    1e300};
  switch (in->ConsumeIntegralInRange<int>(0, depth < 3 ? 7 : 5)) {
    case 0:
      return XmlRpc::XmlRpcValue(in->ConsumeBool());
    case 1:
      return XmlRpc::XmlRpcValue(in->ConsumeIntegral<int>());
    case 2:
      return XmlRpc::XmlRpcValue(in->ConsumeFloatingPoint<double>());
    case 3:
      return XmlRpc::XmlRpcValue(in->PickValueInArray(kSpecial));
    case 4:
      return XmlRpc::XmlRpcValue(in->ConsumeRandomLengthString(64));
    case 5:
      return XmlRpc::XmlRpcValue(in->ConsumeIntegralInRange<int>(-3, 70000));
    case 6: {
      XmlRpc::XmlRpcValue list;
      list.setSize(in->ConsumeIntegralInRange<int>(0, 4));
      for (int i = 0; i < list.size(); ++i) list[i] = MakeValue(in, depth + 1);
      return list;
    }
    default: {
      XmlRpc::XmlRpcValue dict;
      dict.begin();  // makes it a (possibly empty) struct
      const int n = in->ConsumeIntegralInRange<int>(0, 4);
      for (int i = 0; i < n; ++i)
        dict[in->ConsumeRandomLengthString(16)] = MakeValue(in, depth + 1);
      return dict;
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace air_hloc;
  static const std::vector<std::string> names = NodeParameterNames();
  FuzzedDataProvider in(data, size);
  XmlRpc::XmlRpcValue params;
  if (in.ConsumeIntegralInRange<int>(0, 15) == 0) {
    params = MakeValue(&in, 0);  // not even a dictionary
  } else {
    params.begin();
    const int n = in.ConsumeIntegralInRange<int>(0, 12);
    for (int i = 0; i < n && in.remaining_bytes() > 0; ++i) {
      const std::string key = in.ConsumeBool()
                                  ? names[in.ConsumeIntegralInRange<size_t>(0, names.size() - 1)]
                                  : in.ConsumeRandomLengthString(24);
      params[key] = MakeValue(&in, 0);
    }
  }
  NodeOptions options;
  std::vector<std::string> unknown;
  std::string error;
  if (!NodeOptionsFromXmlRpc(params, &options, &unknown, &error)) {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
    return 0;
  }
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    AIR_HLOC_FUZZ_CHECK(e.what()[0] != '\0');
    return 0;
  }
  // Accepted options convert to the ROS durations the node makes of them (ros::Duration
  // throws std::runtime_error for values beyond its 32-bit seconds).
  const TfBridgeOptions& tf = options.tf;
  try {
    (void)ros::Duration(tf.transform_tolerance);
    (void)ros::Duration(tf.tf_timeout);
    if (tf.republish_rate > 0) (void)ros::Duration(1.0 / tf.republish_rate);
    (void)ros::Duration(options.relocalise_timeout);
    (void)ros::Duration(options.skip_hard_max_age);
  } catch (const std::exception& e) {
    fprintf(stderr, "accepted options do not convert: %s\n", e.what());
    abort();
  }
  return 0;
}
