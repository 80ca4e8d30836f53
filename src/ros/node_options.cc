#include "air_hloc/ros/node_options.h"

#include <ros/console.h>

#include <cmath>
#include <stdexcept>

#include "air_hloc/options/localiser_options_registry.h"

namespace air_hloc {
namespace {

std::string TypeName(XmlRpc::XmlRpcValue::Type type) {
  switch (type) {
    case XmlRpc::XmlRpcValue::TypeBoolean:
      return "a bool";
    case XmlRpc::XmlRpcValue::TypeInt:
      return "an int";
    case XmlRpc::XmlRpcValue::TypeDouble:
      return "a double";
    case XmlRpc::XmlRpcValue::TypeString:
      return "a string";
    case XmlRpc::XmlRpcValue::TypeArray:
      return "a list";
    case XmlRpc::XmlRpcValue::TypeStruct:
      return "a dictionary";
    default:
      return "of another type";
  }
}

bool ToBool(const XmlRpc::XmlRpcValue& v, bool* out, std::string* e) {
  if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) {
    *e = "must be a bool (true/false), got " + TypeName(v.getType());
    return false;
  }
  *out = static_cast<bool>(const_cast<XmlRpc::XmlRpcValue&>(v));
  return true;
}

bool ToDouble(const XmlRpc::XmlRpcValue& v, double* out, std::string* e) {
  auto& m = const_cast<XmlRpc::XmlRpcValue&>(v);
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
    *out = static_cast<double>(m);
  } else if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    *out = static_cast<int>(m);
  } else {
    *e = "must be a number, got " + TypeName(v.getType());
    return false;
  }
  if (!std::isfinite(*out)) {
    *e = "must be finite";
    return false;
  }
  return true;
}

bool ToInt(const XmlRpc::XmlRpcValue& v, int* out, std::string* e) {
  auto& m = const_cast<XmlRpc::XmlRpcValue&>(v);
  if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {
    *out = static_cast<int>(m);
    return true;
  }
  if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
    const double d = static_cast<double>(m);
    if (std::floor(d) == d && std::abs(d) < 2e9) {
      *out = static_cast<int>(d);
      return true;
    }
  }
  *e = "must be an integer, got " + TypeName(v.getType());
  return false;
}

bool ToString(const XmlRpc::XmlRpcValue& v, std::string* out, std::string* e) {
  if (v.getType() != XmlRpc::XmlRpcValue::TypeString) {
    *e = "must be a string, got " + TypeName(v.getType());
    return false;
  }
  *out = static_cast<std::string>(const_cast<XmlRpc::XmlRpcValue&>(v));
  return true;
}

// An XmlRpc value as the entry's type (an integral double counts as an int, an int as a
// double).
bool ToOptionValue(const XmlRpc::XmlRpcValue& v, const OptionEntry& entry, OptionValue* out,
                   std::string* e) {
  if (entry.IsBool()) {
    bool b = false;
    if (!ToBool(v, &b, e)) return false;
    *out = b;
  } else if (entry.IsInt()) {
    int i = 0;
    if (!ToInt(v, &i, e)) return false;
    *out = i;
  } else if (entry.IsDouble()) {
    double d = 0;
    if (!ToDouble(v, &d, e)) return false;
    *out = d;
  } else {
    std::string s;
    if (!ToString(v, &s, e)) return false;
    *out = s;
  }
  return true;
}

// The node's own parameters (map, frames, corrections, scheduling); the localiser's come
// from RegisterLocaliserOptions.
void RegisterFrameOptions(NodeOptions* o, OptionRegistry* r) {
  r->Add("map_path", &o->map_path, "map file from air_hloc_build_map (required)", kNodeOption);
  RegisterMapLoadOptions(&o->map_mmap, &o->map_verify_checksum, r);
  TfBridgeOptions* tf = &o->tf;
  r->Add("map_frame", &tf->map_frame, "REP-105 frame of the map and of ~pose", kNodeOption);
  r->Add("odom_frame", &tf->odom_frame, "the VIO's frame (map_frame -> odom_frame)", kNodeOption);
  r->Add("publish_tf", &tf->publish_tf, "broadcast map->odom", kNodeOption);
  r->Add("transform_tolerance", &tf->transform_tolerance, "s, future-dating of map->odom",
         kNodeOption)
      .Min(0)
      .Max(60);
  r->Add("tf_timeout", &tf->tf_timeout, "s, wait for odom->camera at the image stamp", kNodeOption)
      .Min(0)
      .Max(10);
  r->Add("tf_republish_rate", &tf->republish_rate,
         "Hz, republication of the correction (0: off; else at least 0.001)", kNodeOption)
      .Min(0)
      .Max(1000);
  r->Add("base_frame", &o->base_frame, "~pose is map_from_base for this frame (\"\": the camera)",
         kNodeOption);
}

void RegisterGateOptions(CorrectionGateOptions* gate, double* blend_time, OptionRegistry* r) {
  r->Add("correction_dof", &gate->dof, "6: full correction; 4: x, y, z, yaw (4 or 6)", kNodeOption)
      .Min(4)
      .Max(6);
  r->Add("gate_probability", &gate->gate_probability, "chi-square mass of the Mahalanobis gate",
         kNodeOption)
      .Min(0, kOpen)
      .Max(1, kOpen);
  r->Add("correction_agreement_frames", &gate->agreement_frames,
         "consecutive agreeing out-of-gate poses that move map->odom", kNodeOption)
      .Min(1);
  r->Add("correction_agreement_min_seconds", &gate->agreement_min_seconds,
         "away from a correction, the agreeing poses must span this long (s)", kNodeOption)
      .Min(0);
  r->Add("first_correction_confidence", &gate->first_correction_confidence,
         "a first pose this confident corrects alone (>1: never)", kNodeOption)
      .Min(0);
  r->Add("vio_drift_rate", &gate->vio_drift_rate, "VIO position std per metre travelled",
         kNodeOption)
      .Min(0);
  r->Add("vio_rotation_drift_rate", &gate->vio_rotation_drift_rate,
         "rad, VIO rotation std per metre travelled", kNodeOption)
      .Min(0);
  r->Add("gate_min_position_sigma", &gate->min_position_sigma,
         "m, floor under a pose's position std in the gate", kNodeOption)
      .Min(0, kOpen);
  r->Add("gate_min_rotation_sigma_deg", &gate->min_rotation_sigma_deg,
         "deg, floor under a pose's rotation std in the gate", kNodeOption)
      .Min(0, kOpen);
  r->Add("correction_blend_time", blend_time, "s, small accepted changes are blended in",
         kNodeOption)
      .Min(0)
      .Max(3600);
}

void RegisterScheduleOptions(NodeOptions* o, OptionRegistry* r) {
  r->Add("max_rate", &o->max_rate, "Hz, localise at most this often (0: no limit)", kNodeOption)
      .Min(0)
      .Max(1000);
  r->Add("skip_hard_queries", &o->skip_hard_queries, "skip hard queries while the VIO is healthy",
         kNodeOption);
  r->Add("skip_hard_max_age", &o->skip_hard_max_age,
         "s, VIO counts as healthy this long after a correction", kNodeOption)
      .Min(0, kOpen)
      .Max(3600);
  r->Add("prior_retrieval", &o->prior_retrieval,
         "re-rank retrieval by the pose the correction and the VIO predict", kNodeOption);
  r->Add("prior_max_failures", &o->prior_max_failures,
         "after this many failures in a row, retrieval is global again", kNodeOption)
      .Min(1);
  r->Add("relocalise_timeout", &o->relocalise_timeout,
         "s, ~relocalise with no image waits this long", kNodeOption)
      .Min(0, kOpen)
      .Max(3600);
  r->Add("relocalise_max_k", &o->relocalise_max_k, "largest k a ~relocalise call may ask for",
         kNodeOption)
      .Min(1)
      .Max(10000);
  r->Add("time_jump_threshold", &o->time_jump_threshold,
         "s, a stamp this far before the newest is a clock jump back", kNodeOption)
      .Min(0, kOpen)
      .Max(3600);
}

// What the node shows rviz of its map.
void RegisterDisplayOptions(NodeOptions* o, OptionRegistry* r) {
  r->Add("map_points_max", &o->map_points_max,
         "~map_points (latched) carries at most this many map points (0: off)", kNodeOption)
      .Min(0)
      .Max(50000000);
  r->Add("map_camera_scale", &o->map_camera_scale,
         "m, depth of the map's camera frustums on ~map_cameras (0: off)", kNodeOption)
      .Min(0)
      .Max(100);
}

// Keys that belong to others in the node's private namespace (image_transport's choice of
// transport, diagnostic_updater's period): not typos.
bool IsForeignKey(const std::string& key) {
  return key == "image_transport" || key == "diagnostic_period" || key == "use_sim_time";
}

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

}  // namespace

void RegisterNodeOptions(NodeOptions* o, OptionRegistry* r) {
  RegisterFrameOptions(o, r);
  RegisterGateOptions(&o->tf.gate, &o->tf.blend_time, r);
  RegisterScheduleOptions(o, r);
  RegisterDisplayOptions(o, r);
  RegisterLocaliserOptions(&o->localiser, &o->preset, r);
}

std::vector<std::string> NodeParameterNames() {
  NodeOptions defaults;
  OptionRegistry registry;
  RegisterNodeOptions(&defaults, &registry);
  std::vector<std::string> names;
  for (const OptionEntry& e : registry.entries()) {
    if (e.front_ends & kNodeOption) names.push_back(e.name);
  }
  return names;
}

void NodeOptions::Check() const {
  Require(!map_path.empty(), "parameter ~map_path is required (a map from air_hloc_build_map)");
  Require(!tf.map_frame.empty(), "parameter ~map_frame must not be empty");
  Require(!tf.odom_frame.empty(), "parameter ~odom_frame must not be empty");
  Require(tf.map_frame != tf.odom_frame,
          "parameters ~map_frame and ~odom_frame must differ (both '" + tf.map_frame + "')");
  // Durations are bounded, not only signed: stamp arithmetic and condition-variable waits
  // on them must stay far inside ros::Time's and std::chrono's ranges.
  Require(tf.transform_tolerance >= 0 && tf.transform_tolerance <= 60,
          "parameter ~transform_tolerance must be in [0, 60] s");
  Require(tf.tf_timeout >= 0 && tf.tf_timeout <= 10, "parameter ~tf_timeout must be in [0, 10] s");
  // The timer's period is 1 / rate: a tiny rate would overflow ros::Duration.
  Require(tf.republish_rate == 0 || (tf.republish_rate >= 1e-3 && tf.republish_rate <= 1000),
          "parameter ~tf_republish_rate must be 0 (off) or in [0.001, 1000] Hz");
  Require(base_frame != tf.map_frame && base_frame != tf.odom_frame,
          "parameter ~base_frame must differ from ~map_frame and ~odom_frame");
  Require(tf.blend_time >= 0 && tf.blend_time <= 3600,
          "parameter ~correction_blend_time must be in [0, 3600] s");
  try {
    tf.gate.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("bad correction gate parameter: ") + e.what());
  }
  Require(max_rate >= 0 && max_rate <= 1000,
          "parameter ~max_rate must be in [0, 1000] Hz (0: no limit)");
  Require(skip_hard_max_age > 0 && skip_hard_max_age <= 3600,
          "parameter ~skip_hard_max_age must be in (0, 3600] s");
  Require(prior_max_failures >= 1, "parameter ~prior_max_failures must be >= 1");
  Require(relocalise_timeout > 0 && relocalise_timeout <= 3600,
          "parameter ~relocalise_timeout must be in (0, 3600] s");
  Require(relocalise_max_k >= 1 && relocalise_max_k <= 10000,
          "parameter ~relocalise_max_k must be in [1, 10000]");
  Require(time_jump_threshold > 0 && time_jump_threshold <= 3600,
          "parameter ~time_jump_threshold must be in (0, 3600] s");
  // Bounded so that a latched cloud stays a sane message (16 bytes a point).
  Require(map_points_max >= 0 && map_points_max <= 50000000,
          "parameter ~map_points_max must be in [0, 50000000] (0: no ~map_points)");
  Require(map_camera_scale >= 0 && map_camera_scale <= 100,
          "parameter ~map_camera_scale must be in [0, 100] m (0: no ~map_cameras)");
  try {
    localiser.Check();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("bad localiser parameter: ") + e.what());
  }
}

bool NodeOptionsFromXmlRpc(const XmlRpc::XmlRpcValue& params, NodeOptions* options,
                           std::vector<std::string>* unknown, std::string* error) {
  if (params.getType() == XmlRpc::XmlRpcValue::TypeInvalid) return true;  // nothing set
  if (params.getType() != XmlRpc::XmlRpcValue::TypeStruct) {
    if (error) *error = "the node's parameters are not a dictionary";
    return false;
  }
  OptionRegistry registry;
  RegisterNodeOptions(options, &registry);
  if (unknown) {
    for (auto it = params.begin(); it != params.end(); ++it) {
      const OptionEntry* entry = registry.Find(it->first);
      if ((!entry || !(entry->front_ends & kNodeOption)) && !IsForeignKey(it->first))
        unknown->push_back(it->first);
    }
  }
  for (const OptionEntry& entry : registry.entries()) {
    if (!(entry.front_ends & kNodeOption) || !params.hasMember(entry.name)) continue;
    OptionValue value;
    std::string message;
    if (!ToOptionValue(params[entry.name], entry, &value, &message) ||
        !registry.Set(entry.name, value, &message)) {
      if (error) *error = "parameter ~" + entry.name + ": " + message;
      return false;
    }
  }
  std::string message;
  if (!ResolveAirOptions(registry, options->preset, &options->localiser, &message)) {
    if (error) *error = "parameter ~preset: " + message;
    return false;
  }
  return true;
}

bool LoadNodeOptions(const ros::NodeHandle& private_nh, NodeOptions* options, std::string* error) {
  XmlRpc::XmlRpcValue params;
  // The whole private namespace in one call; absent when no parameter is set.
  private_nh.getParam(private_nh.getNamespace(), params);
  std::vector<std::string> unknown;
  if (!NodeOptionsFromXmlRpc(params, options, &unknown, error)) return false;
  if (!unknown.empty()) {
    std::string list;
    for (const std::string& k : unknown) list += (list.empty() ? "" : ", ") + k;
    ROS_WARN("ignoring unknown parameters in %s: %s (typo?)", private_nh.getNamespace().c_str(),
             list.c_str());
  }
  try {
    options->Check();
  } catch (const std::invalid_argument& e) {
    if (error) *error = e.what();
    return false;
  }
  return true;
}

}  // namespace air_hloc
