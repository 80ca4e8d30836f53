#include "air_hloc/ros/node_options.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace air_hloc {
namespace {

XmlRpc::XmlRpcValue Params() {
  XmlRpc::XmlRpcValue p;
  p["map_path"] = std::string("/tmp/x.map");
  return p;
}

TEST(NodeOptions, DefaultsFollowTheCore) {
  NodeOptions o;
  const LocaliserOptions core;
  EXPECT_EQ(o.localiser.air.k, core.air.k);
  EXPECT_EQ(o.localiser.min_inliers, core.min_inliers);
  EXPECT_EQ(o.tf.map_frame, "map");
  EXPECT_EQ(o.tf.odom_frame, "odom");
  EXPECT_THROW(o.Check(), std::invalid_argument);  // no map_path
  o.map_path = "/tmp/x.map";
  EXPECT_NO_THROW(o.Check());
}

TEST(NodeOptions, ReadsEveryGroup) {
  XmlRpc::XmlRpcValue p = Params();
  p["mode"] = std::string("fixed");
  p["k"] = 7;
  p["gamma_low"] = 0.3;
  p["gamma_high"] = 1;  // an int where a double goes is fine
  p["ratio"] = 0.9;
  p["ransac_max_error"] = 6.0;
  p["ransac_max_iterations"] = 500;
  p["min_inliers"] = 30;
  p["early_exit"] = true;
  p["escalate_on_failure"] = false;  // the defaults are true
  p["escalate_unverified"] = false;
  p["min_confidence"] = 0.6;
  p["early_exit_batch_size"] = 3;
  p["publish_tf"] = false;
  p["odom_frame"] = std::string("vio_odom");
  p["max_rate"] = 2.5;
  p["skip_hard_queries"] = true;
  NodeOptions o;
  std::vector<std::string> unknown;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, &unknown, &error)) << error;
  EXPECT_TRUE(unknown.empty());
  EXPECT_EQ(o.localiser.air.mode, RetrievalMode::kFixed);
  EXPECT_EQ(o.localiser.air.k, 7);
  EXPECT_DOUBLE_EQ(o.localiser.air.gamma_low, 0.3);
  EXPECT_DOUBLE_EQ(o.localiser.air.gamma_high, 1.0);
  EXPECT_DOUBLE_EQ(o.localiser.matcher.ratio, 0.9);
  EXPECT_DOUBLE_EQ(o.localiser.ransac.max_error, 6.0);
  EXPECT_EQ(o.localiser.ransac.max_iterations, 500);
  EXPECT_EQ(o.localiser.min_inliers, 30);
  EXPECT_TRUE(o.localiser.early_exit.enabled);
  EXPECT_FALSE(o.localiser.escalate_on_failure);
  EXPECT_FALSE(o.localiser.escalate_unverified);
  EXPECT_DOUBLE_EQ(o.localiser.min_confidence, 0.6);
  EXPECT_EQ(o.localiser.early_exit.batch_size, 3);
  EXPECT_FALSE(o.tf.publish_tf);
  EXPECT_EQ(o.tf.odom_frame, "vio_odom");
  EXPECT_DOUBLE_EQ(o.max_rate, 2.5);
  EXPECT_TRUE(o.skip_hard_queries);
  EXPECT_NO_THROW(o.Check());
}

TEST(NodeOptions, GateAndBaseFrameParameters) {
  NodeOptions defaults;
  EXPECT_EQ(defaults.base_frame, "base_link");
  EXPECT_EQ(defaults.tf.gate.dof, 6);
  EXPECT_EQ(defaults.tf.gate.agreement_frames, 2);
  XmlRpc::XmlRpcValue p = Params();
  p["base_frame"] = std::string("");
  p["correction_dof"] = 4;
  p["correction_agreement_frames"] = 3;
  p["first_correction_confidence"] = 2.0;
  p["vio_drift_rate"] = 0.05;
  p["correction_blend_time"] = 0.5;
  NodeOptions o;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << error;
  EXPECT_TRUE(o.base_frame.empty());
  EXPECT_EQ(o.tf.gate.dof, 4);
  EXPECT_EQ(o.tf.gate.agreement_frames, 3);
  EXPECT_DOUBLE_EQ(o.tf.gate.first_correction_confidence, 2.0);
  EXPECT_DOUBLE_EQ(o.tf.gate.vio_drift_rate, 0.05);
  EXPECT_DOUBLE_EQ(o.tf.blend_time, 0.5);
  EXPECT_NO_THROW(o.Check());
  o.tf.gate.dof = 5;
  try {
    o.Check();
    ADD_FAILURE() << "correction_dof 5 accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("correction_dof"), std::string::npos) << e.what();
  }
  o.tf.gate.dof = 6;
  o.base_frame = "odom";
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

TEST(NodeOptions, MapLoadingParameters) {
  NodeOptions o;
  EXPECT_TRUE(o.map_mmap);  // start-up that does not grow with the map
  EXPECT_TRUE(o.map_verify_checksum);
  XmlRpc::XmlRpcValue p = Params();
  p["map_mmap"] = false;
  p["map_verify_checksum"] = false;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << error;
  EXPECT_FALSE(o.map_mmap);
  EXPECT_FALSE(o.map_verify_checksum);
  p["map_mmap"] = std::string("yes");
  EXPECT_FALSE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error));
  EXPECT_NE(error.find("~map_mmap"), std::string::npos) << error;
}

TEST(NodeOptions, WrongTypeNamesTheParameter) {
  XmlRpc::XmlRpcValue p = Params();
  p["k"] = std::string("ten");
  NodeOptions o;
  std::string error;
  EXPECT_FALSE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error));
  EXPECT_NE(error.find("~k"), std::string::npos) << error;
  p["k"] = 2.5;  // not an integer
  EXPECT_FALSE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error));
  EXPECT_NE(error.find("~k"), std::string::npos) << error;
  XmlRpc::XmlRpcValue q = Params();
  q["mode"] = std::string("adaptive");
  EXPECT_FALSE(NodeOptionsFromXmlRpc(q, &o, nullptr, &error));
  EXPECT_NE(error.find("adaptive"), std::string::npos) << error;
}

TEST(NodeOptions, BadValuesFailCheckWithOneLine) {
  auto check_fails = [](const char* key, XmlRpc::XmlRpcValue value, const std::string& needle) {
    XmlRpc::XmlRpcValue p = Params();
    p[key] = value;
    NodeOptions o;
    std::string error;
    ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << key << ": " << error;
    try {
      o.Check();
      ADD_FAILURE() << key << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(needle), std::string::npos) << what;
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    }
  };
  check_fails("k", 0, "k");
  check_fails("min_inliers", 2, "min_inliers");
  check_fails("ransac_confidence", 1.5, "confidence");
  check_fails("max_rate", -1.0, "~max_rate");
  check_fails("tf_timeout", -0.1, "~tf_timeout");
  check_fails("odom_frame", std::string("map"), "must differ");
  // Huge durations overflowed ros::Time in the tf timer and std::chrono in the service wait.
  check_fails("transform_tolerance", 1e12, "~transform_tolerance");
  check_fails("relocalise_timeout", 1e300, "~relocalise_timeout");
  check_fails("skip_hard_max_age", 1e15, "~skip_hard_max_age");
  check_fails("max_rate", 1e9, "~max_rate");
  check_fails("relocalise_max_k", 0, "~relocalise_max_k");
  check_fails("relocalise_max_k", 2000000000, "~relocalise_max_k");
  check_fails("time_jump_threshold", 0.0, "~time_jump_threshold");
  check_fails("time_jump_threshold", 1e10, "~time_jump_threshold");
}

TEST(NodeOptions, UnknownKeysAreReported) {
  XmlRpc::XmlRpcValue p = Params();
  p["gama_low"] = 0.3;
  p["image_transport"] = std::string("compressed");  // image_transport's own parameter
  NodeOptions o;
  std::vector<std::string> unknown;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, &unknown, &error)) << error;
  EXPECT_EQ(unknown, std::vector<std::string>{"gama_low"});
}

TEST(NodeOptions, PresetThenExplicitThreshold) {
  XmlRpc::XmlRpcValue p = Params();
  p["preset"] = std::string("eigenplaces");
  p["gamma_low"] = 0.123;
  NodeOptions o;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << error;
  AirOptions preset = AirOptions::EigenPlacesPreset();
  EXPECT_DOUBLE_EQ(o.localiser.air.gamma_high, preset.gamma_high);
  EXPECT_DOUBLE_EQ(o.localiser.air.gamma_low, 0.123);
  p["preset"] = std::string("resnet");
  EXPECT_FALSE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error));
  EXPECT_NE(error.find("resnet"), std::string::npos) << error;
}

TEST(NodeOptions, ShippedConfigNamesOnlyKnownParameters) {
  // config/air_hloc.yaml is the user's reference: every key in it must be one the node
  // reads, and every parameter the node reads must be documented there (map_path is set
  // by the launch file).
  std::ifstream in(std::string(AIR_HLOC_SOURCE_DIR) + "/config/air_hloc.yaml");
  ASSERT_TRUE(in.good());
  std::vector<std::string> keys;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line[0] == ' ') continue;
    const size_t colon = line.find(':');
    if (colon != std::string::npos) keys.push_back(line.substr(0, colon));
  }
  const std::vector<std::string> names = NodeParameterNames();
  for (const std::string& k : keys) {
    EXPECT_NE(std::find(names.begin(), names.end(), k), names.end()) << "unknown key " << k;
  }
  for (const std::string& n : names) {
    if (n == "map_path") continue;
    EXPECT_NE(std::find(keys.begin(), keys.end(), n), keys.end()) << "undocumented " << n;
  }
}

}  // namespace
}  // namespace air_hloc
