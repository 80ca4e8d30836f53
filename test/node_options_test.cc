#include "air_hloc/ros/node_options.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "air_hloc/features/onnx_engine.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/options/localiser_options_registry.h"
#include "support/option_ranges.h"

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
  EXPECT_EQ(o.localiser.confidence.min_inliers, core.confidence.min_inliers);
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
  EXPECT_EQ(o.localiser.confidence.min_inliers, 30);
  EXPECT_TRUE(o.localiser.early_exit.enabled);
  EXPECT_FALSE(o.localiser.escalate_on_failure);
  EXPECT_FALSE(o.localiser.escalate_unverified);
  EXPECT_DOUBLE_EQ(o.localiser.confidence.min_confidence, 0.6);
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
  EXPECT_DOUBLE_EQ(defaults.tf.gate.agreement_min_seconds, 0.5);
  XmlRpc::XmlRpcValue p = Params();
  p["base_frame"] = std::string("");
  p["correction_dof"] = 4;
  p["correction_agreement_frames"] = 3;
  p["correction_agreement_min_seconds"] = 1.5;
  p["first_correction_confidence"] = 2.0;
  p["vio_drift_rate"] = 0.05;
  p["correction_blend_time"] = 0.5;
  NodeOptions o;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << error;
  EXPECT_TRUE(o.base_frame.empty());
  EXPECT_EQ(o.tf.gate.dof, 4);
  EXPECT_EQ(o.tf.gate.agreement_frames, 3);
  EXPECT_DOUBLE_EQ(o.tf.gate.agreement_min_seconds, 1.5);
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
    std::string what;
    // Outside the registry's range: refused while parsing; otherwise by Check().
    if (NodeOptionsFromXmlRpc(p, &o, nullptr, &what)) {
      try {
        o.Check();
        ADD_FAILURE() << key << " accepted";
        return;
      } catch (const std::invalid_argument& e) {
        what = e.what();
      }
    }
    EXPECT_NE(what.find(needle), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  };
  check_fails("k", 0, "k");
  check_fails("min_inliers", 2, "min_inliers");
  check_fails("ransac_confidence", 1.5, "confidence");
  check_fails("max_rate", -1.0, "~max_rate");
  check_fails("tf_timeout", -0.1, "~tf_timeout");
  // A period of 1 / rate beyond ros::Duration's range (found by node_options_fuzz).
  check_fails("tf_republish_rate", 1e-300, "~tf_republish_rate");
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
  check_fails("dnn_engine", std::string("tensorrt"), "~dnn_engine");
  // Asked for in a build without it: the node stops at start-up, saying so.
  if (!OnnxRuntimeBuilt())
    check_fails("dnn_engine", std::string("onnxruntime"), "this build has no ONNX Runtime");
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

TEST(NodeOptions, NoEscalationMeansNoneUnlessUnverifiedIsAskedFor) {
  // The same rule as air_hloc_localise's --no-escalate: both go through ResolveAirOptions.
  XmlRpc::XmlRpcValue p = Params();
  p["escalate_on_failure"] = false;
  NodeOptions o;
  std::string error;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &o, nullptr, &error)) << error;
  EXPECT_FALSE(o.localiser.escalate_on_failure);
  EXPECT_FALSE(o.localiser.escalate_unverified);
  p["escalate_unverified"] = true;
  NodeOptions asked;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(p, &asked, nullptr, &error)) << error;
  EXPECT_TRUE(asked.localiser.escalate_unverified);
  NodeOptions defaults;
  ASSERT_TRUE(NodeOptionsFromXmlRpc(Params(), &defaults, nullptr, &error)) << error;
  EXPECT_TRUE(defaults.localiser.escalate_unverified);
}

// The node's entries of the option registry, on default-constructed options.
struct NodeRegistry {
  NodeOptions options;
  OptionRegistry registry;
  NodeRegistry() { RegisterNodeOptions(&options, &registry); }
};

struct NodeProbe : testing::RangeProbe {
  NodeProbe() { node.options.map_path = "/some/map"; }
  OptionRegistry* registry() override { return &node.registry; }
  void Check() const override { node.options.Check(); }
  NodeRegistry node;
};

TEST(NodeOptions, RangesAgreeWithCheck) {
  // The localiser's entries are probed by option_registry_test; these are the node's own.
  int localiser_ranged = 0;
  {
    LocaliserOptions options;
    std::string preset;
    OptionRegistry r;
    RegisterLocaliserOptions(&options, &preset, &r);
    for (const OptionEntry& e : r.entries()) localiser_ranged += e.range.IsBounded();
  }
  const int ranged = testing::ExpectRangesAgreeWithCheck(
      [] { return std::make_unique<NodeProbe>(); }, testing::LocaliserRangePartners(),
      testing::LocaliserRangeExempt());
  EXPECT_GE(ranged - localiser_ranged, 15);
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

// Whether a default as the docs, the YAML or --help write it ("8", "0.1", "true", "air",
// "\"\"") is the registry's.
bool SameValue(const OptionValue& value, std::string text) {
  text = Trim(text);
  if (text.size() >= 2 && text.front() == '"' && text.back() == '"')
    text = text.substr(1, text.size() - 2);
  if (const bool* b = std::get_if<bool>(&value)) return text == (*b ? "true" : "false");
  if (const std::string* str = std::get_if<std::string>(&value)) return text == *str;
  const double expected =
      std::holds_alternative<int>(value) ? std::get<int>(value) : std::get<double>(value);
  char* end = nullptr;
  const double got = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' && std::abs(got - expected) <= 1e-12;
}

TEST(NodeOptions, ShippedConfigMatchesTheRegistry) {
  // config/air_hloc.yaml is the user's reference: every key in it is one the node reads,
  // every parameter the node reads is there (map_path is set by the launch file), with the
  // registry's default. A commented "# key: value" line documents a parameter whose mere
  // presence changes behaviour (gamma_*: given, they turn calibrated thresholds off).
  std::ifstream in(std::string(AIR_HLOC_SOURCE_DIR) + "/config/air_hloc.yaml");
  ASSERT_TRUE(in.good());
  const NodeRegistry node;
  std::vector<std::string> keys;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == ' ') continue;
    const bool commented = line[0] == '#';
    std::string body = commented ? Trim(line.substr(1)) : line;
    const size_t colon = body.find(':');
    if (colon == std::string::npos) continue;
    const std::string key = body.substr(0, colon);
    const OptionEntry* entry = node.registry.Find(key);
    if (commented && (!entry || key == "map_path")) continue;  // prose
    ASSERT_NE(entry, nullptr) << "unknown key " << key;
    EXPECT_TRUE(entry->front_ends & kNodeOption) << key;
    keys.push_back(key);
    std::string value = Trim(body.substr(colon + 1));
    if (value.empty() || value[0] != '"')
      value = value.substr(0, value.find('#'));
    else
      value = value.substr(0, value.find('"', 1) + 1);
    EXPECT_TRUE(SameValue(entry->default_value, value))
        << key << ": " << value << " against " << OptionValueText(entry->default_value);
  }
  for (const std::string& n : NodeParameterNames()) {
    if (n == "map_path") continue;
    EXPECT_NE(std::find(keys.begin(), keys.end(), n), keys.end()) << "undocumented " << n;
  }
}

// Backquoted tokens of a table cell.
std::vector<std::string> Quoted(const std::string& cell) {
  std::vector<std::string> out;
  for (size_t a = cell.find('`'); a != std::string::npos; a = cell.find('`', a + 1)) {
    const size_t b = cell.find('`', a + 1);
    if (b == std::string::npos) break;
    out.push_back(cell.substr(a + 1, b - a - 1));
    a = b;
  }
  return out;
}

TEST(NodeOptions, RosDocsParameterTableMatchesTheRegistry) {
  std::ifstream in(std::string(AIR_HLOC_SOURCE_DIR) + "/docs/ros.md");
  ASSERT_TRUE(in.good());
  const NodeRegistry node;
  std::vector<std::string> documented;
  std::string line;
  bool in_table = false;
  while (std::getline(in, line)) {
    if (line.rfind("| parameter | default |", 0) == 0) {
      in_table = true;
      continue;
    }
    if (!in_table || line.rfind("|---", 0) == 0) continue;
    if (line.empty() || line[0] != '|') break;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    std::string cell;
    while (cells.size() < 3 && std::getline(ss, cell, '|')) cells.push_back(cell);
    ASSERT_EQ(cells.size(), 3u) << line;
    const std::vector<std::string> names = Quoted(cells[0]);
    const std::vector<std::string> defaults = Quoted(cells[1]);
    // One range for every name of the row, or one each ("-": none); no range: none at all.
    const std::vector<std::string> ranges = Quoted(cells[2]);
    ASSERT_TRUE(ranges.size() <= 1 || ranges.size() == names.size()) << line;
    for (size_t i = 0; i < names.size(); ++i) {
      const OptionEntry* entry = node.registry.Find(names[i]);
      ASSERT_NE(entry, nullptr) << "docs/ros.md names unknown parameter " << names[i];
      documented.push_back(names[i]);
      const std::string range = ranges.empty() ? "" : ranges[ranges.size() == 1 ? 0 : i];
      EXPECT_EQ(range == "-" ? "" : range, entry->range.Text())
          << names[i] << ": docs/ros.md's range differs from the registry's";
      if (names[i] == "map_path") continue;  // (required)
      ASSERT_FALSE(defaults.empty()) << line;
      const std::string& d = defaults[defaults.size() == names.size() ? i : 0];
      EXPECT_TRUE(SameValue(entry->default_value, d))
          << names[i] << ": docs say " << d << ", the registry "
          << OptionValueText(entry->default_value);
    }
  }
  for (const std::string& n : NodeParameterNames()) {
    EXPECT_NE(std::find(documented.begin(), documented.end(), n), documented.end())
        << "docs/ros.md's parameter table lacks " << n;
  }
}

// A tool's stdout and stderr; *status: its exit code.
std::string ToolOutput(const std::string& args, int* status) {
  const std::string command = std::string(AIR_HLOC_BIN_DIR) + "/" + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return "cannot run " + command;
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  const int raw = pclose(pipe);
  *status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return out;
}

TEST(NodeOptions, LocaliseHelpShowsEveryCliEntryWithItsDefault) {
  // air_hloc_localise registers the same localiser entries as the node (and the map
  // loading's, with MapLoadOptions' defaults); --help must show each flag, its older
  // spellings and its default.
  LocaliserOptions options;
  MapLoadOptions load;
  std::string preset;
  OptionRegistry registry;
  RegisterLocaliserOptions(&options, &preset, &registry);
  RegisterMapLoadOptions(&load.memory_map, &load.verify_checksum, &registry);
  int status = -1;
  const std::string help = ToolOutput("air_hloc_localise --help", &status);
  ASSERT_EQ(status, 0) << help;
  std::vector<std::string> lines;
  std::stringstream ss(help);
  for (std::string line; std::getline(ss, line);) lines.push_back(line);
  for (const OptionEntry& e : registry.entries()) {
    if (!(e.front_ends & kCliOption)) continue;
    // CLI11: "  --name,--alias TYPE=default  help", the help perhaps on the next line.
    size_t at = 0;
    std::string names;
    for (; at < lines.size(); ++at) {
      std::stringstream tokens(lines[at]);
      tokens >> names;
      if ((names + ",").find(e.CliFlag() + ",") == 0 || names.find(e.CliFlag() + "{") == 0) break;
    }
    ASSERT_LT(at, lines.size()) << e.CliFlag() << " missing from --help:\n" << help;
    const std::string& line = lines[at];
    for (std::string alias : e.cli_aliases) {
      if (alias[0] == '!') alias = alias.substr(1);
      EXPECT_NE(names.find(alias), std::string::npos) << alias << " in: " << line;
    }
    std::string shown;
    if (e.IsBool()) {
      const std::string text = line + (at + 1 < lines.size() ? lines[at + 1] : "");
      const size_t open = text.find("[default: ");
      ASSERT_NE(open, std::string::npos) << "no default shown: " << text;
      shown = text.substr(open + 10, text.find(']', open) - open - 10);
    } else {
      std::stringstream tokens(line);
      std::string type;
      tokens >> names >> type;
      const size_t eq = type.find('=');
      shown = eq == std::string::npos ? "\"\"" : type.substr(eq + 1);
    }
    EXPECT_TRUE(SameValue(e.default_value, shown))
        << e.CliFlag() << ": --help shows " << shown << ", the registry "
        << OptionValueText(e.default_value);
  }
}

}  // namespace
}  // namespace air_hloc

namespace air_hloc {
namespace {

// The sweep and calibration take the localiser's options from the same registry (less
// the ones each sets itself), with the same names, ranges and refusals.
TEST(NodeOptions, CalibrateAndSweepTakeTheRegistrysLocaliserFlags) {
  int status = -1;
  for (const char* tool : {"air_hloc_calibrate", "air_hloc_sweep"}) {
    SCOPED_TRACE(tool);
    const std::string help = ToolOutput(std::string(tool) + " --help", &status);
    ASSERT_EQ(status, 0) << help;
    for (const char* flag :
         {"--ratio", "--ransac-max-error,--ransac-threshold", "--guided-radius", "--min-inliers",
          "--num-threads,--threads", "--ransac-seed", "--alpha", "--n"}) {
      EXPECT_NE(help.find(flag), std::string::npos) << flag << " missing:\n" << help;
    }
    EXPECT_NE(help.find("[range: (0, 1]]"), std::string::npos) << help;
    EXPECT_EQ(help.find("--mode"), std::string::npos) << "mode is the tool's own";
    // Out of range: refused with the range, exit code 2, before any file is read.
    const std::string required =
        std::string(tool) == "air_hloc_sweep"
            ? " --map /nonexistent --dataset /nonexistent --out /nonexistent"
            : " --map /nonexistent";
    const std::string out = ToolOutput(tool + required + " --ratio 1.5", &status);
    EXPECT_EQ(status, 2) << out;
    EXPECT_NE(out.find("--ratio: must be in (0, 1], got 1.5"), std::string::npos) << out;
  }
  // The sweep sets k per setting; calibration calibrates for the k it is given.
  std::string out = ToolOutput("air_hloc_sweep --help", &status);
  EXPECT_EQ(out.find("--k "), std::string::npos) << out;
  out = ToolOutput("air_hloc_calibrate --help", &status);
  EXPECT_NE(out.find("--k "), std::string::npos) << out;
  EXPECT_EQ(out.find("--gamma-low"), std::string::npos) << "calibration chooses the thresholds";
}

}  // namespace
}  // namespace air_hloc
