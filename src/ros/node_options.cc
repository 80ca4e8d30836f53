#include "air_hloc/ros/node_options.h"

#include <ros/console.h>

#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>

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

// One parameter: how to read it from an XmlRpc value into the options.
using Reader = std::function<bool(const XmlRpc::XmlRpcValue&, NodeOptions*, std::string*)>;

Reader Bool(bool NodeOptions::*field) {
  return [field](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) {
      *e = "must be a bool (true/false), got " + TypeName(v.getType());
      return false;
    }
    o->*field = static_cast<bool>(const_cast<XmlRpc::XmlRpcValue&>(v));
    return true;
  };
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

template <typename Get>
Reader Double(Get get) {
  return [get](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    return ToDouble(v, &get(o), e);
  };
}
template <typename Get>
Reader Int(Get get) {
  return [get](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    return ToInt(v, &get(o), e);
  };
}
template <typename Get>
Reader BoolRef(Get get) {
  return [get](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) {
      *e = "must be a bool (true/false), got " + TypeName(v.getType());
      return false;
    }
    get(o) = static_cast<bool>(const_cast<XmlRpc::XmlRpcValue&>(v));
    return true;
  };
}
template <typename Get>
Reader StringRef(Get get) {
  return [get](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    return ToString(v, &get(o), e);
  };
}
Reader String(std::string NodeOptions::*field) {
  return [field](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
    return ToString(v, &(o->*field), e);
  };
}

#define AIR_HLOC_FIELD(expr) \
  [](NodeOptions * o) -> auto& { return o->expr; }

// In reading order: preset before the thresholds it sets, so explicit values win.
const std::vector<std::pair<std::string, Reader>>& Readers() {
  static const std::vector<std::pair<std::string, Reader>> readers = {
      {"map_path", String(&NodeOptions::map_path)},
      {"map_mmap", Bool(&NodeOptions::map_mmap)},
      {"map_verify_checksum", Bool(&NodeOptions::map_verify_checksum)},
      {"map_frame", StringRef(AIR_HLOC_FIELD(tf.map_frame))},
      {"odom_frame", StringRef(AIR_HLOC_FIELD(tf.odom_frame))},
      {"publish_tf", BoolRef(AIR_HLOC_FIELD(tf.publish_tf))},
      {"transform_tolerance", Double(AIR_HLOC_FIELD(tf.transform_tolerance))},
      {"tf_timeout", Double(AIR_HLOC_FIELD(tf.tf_timeout))},
      {"tf_republish_rate", Double(AIR_HLOC_FIELD(tf.republish_rate))},
      {"base_frame", String(&NodeOptions::base_frame)},
      {"correction_dof", Int(AIR_HLOC_FIELD(tf.gate.dof))},
      {"gate_probability", Double(AIR_HLOC_FIELD(tf.gate.gate_probability))},
      {"correction_agreement_frames", Int(AIR_HLOC_FIELD(tf.gate.agreement_frames))},
      {"first_correction_confidence", Double(AIR_HLOC_FIELD(tf.gate.first_correction_confidence))},
      {"vio_drift_rate", Double(AIR_HLOC_FIELD(tf.gate.vio_drift_rate))},
      {"vio_rotation_drift_rate", Double(AIR_HLOC_FIELD(tf.gate.vio_rotation_drift_rate))},
      {"gate_min_position_sigma", Double(AIR_HLOC_FIELD(tf.gate.min_position_sigma))},
      {"gate_min_rotation_sigma_deg", Double(AIR_HLOC_FIELD(tf.gate.min_rotation_sigma_deg))},
      {"correction_blend_time", Double(AIR_HLOC_FIELD(tf.blend_time))},
      {"max_rate", Double(AIR_HLOC_FIELD(max_rate))},
      {"skip_hard_queries", Bool(&NodeOptions::skip_hard_queries)},
      {"skip_hard_max_age", Double(AIR_HLOC_FIELD(skip_hard_max_age))},
      {"relocalise_timeout", Double(AIR_HLOC_FIELD(relocalise_timeout))},
      {"relocalise_max_k", Int(AIR_HLOC_FIELD(relocalise_max_k))},
      {"time_jump_threshold", Double(AIR_HLOC_FIELD(time_jump_threshold))},
      {"preset",
       [](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
         if (!ToString(v, &o->preset, e)) return false;
         if (!o->preset.empty() && !ApplyAirPreset(o->preset, &o->localiser.air)) {
           *e = "unknown preset '" + o->preset + "' (netvlad, netvlad_aachen, eigenplaces)";
           return false;
         }
         return true;
       }},
      {"mode",
       [](const XmlRpc::XmlRpcValue& v, NodeOptions* o, std::string* e) {
         std::string name;
         if (!ToString(v, &name, e)) return false;
         if (!RetrievalModeFromName(name, &o->localiser.air.mode)) {
           *e = "unknown mode '" + name + "' (air or fixed)";
           return false;
         }
         return true;
       }},
      {"k", Int(AIR_HLOC_FIELD(localiser.air.k))},
      {"gamma_low", Double(AIR_HLOC_FIELD(localiser.air.gamma_low))},
      {"gamma_high", Double(AIR_HLOC_FIELD(localiser.air.gamma_high))},
      {"alpha", Double(AIR_HLOC_FIELD(localiser.air.alpha))},
      {"beta", Double(AIR_HLOC_FIELD(localiser.air.beta))},
      {"n", Int(AIR_HLOC_FIELD(localiser.air.n))},
      {"use_calibrated_thresholds", BoolRef(AIR_HLOC_FIELD(localiser.use_calibrated_thresholds))},
      {"ratio", Double(AIR_HLOC_FIELD(localiser.matcher.ratio))},
      {"mutual", BoolRef(AIR_HLOC_FIELD(localiser.matcher.mutual))},
      {"max_distance", Double(AIR_HLOC_FIELD(localiser.matcher.max_distance))},
      {"ransac_max_error", Double(AIR_HLOC_FIELD(localiser.ransac.max_error))},
      {"ransac_confidence", Double(AIR_HLOC_FIELD(localiser.ransac.confidence))},
      {"ransac_min_iterations", Int(AIR_HLOC_FIELD(localiser.ransac.min_iterations))},
      {"ransac_max_iterations", Int(AIR_HLOC_FIELD(localiser.ransac.max_iterations))},
      {"refine_loss_scale", Double(AIR_HLOC_FIELD(localiser.refine.loss_scale))},
      {"refine_max_iterations", Int(AIR_HLOC_FIELD(localiser.refine.max_num_iterations))},
      {"compute_covariance", BoolRef(AIR_HLOC_FIELD(localiser.refine.compute_covariance))},
      {"early_exit", BoolRef(AIR_HLOC_FIELD(localiser.early_exit.enabled))},
      {"escalate_on_failure", BoolRef(AIR_HLOC_FIELD(localiser.escalate_on_failure))},
      {"min_confidence", Double(AIR_HLOC_FIELD(localiser.min_confidence))},
      {"escalate_unverified", BoolRef(AIR_HLOC_FIELD(localiser.escalate_unverified))},
      {"early_exit_min_inliers", Int(AIR_HLOC_FIELD(localiser.early_exit.min_inliers))},
      {"early_exit_min_next_inlier_ratio",
       Double(AIR_HLOC_FIELD(localiser.early_exit.min_next_inlier_ratio))},
      {"early_exit_min_next_agreeing", Int(AIR_HLOC_FIELD(localiser.early_exit.min_next_agreeing))},
      {"early_exit_min_confidence", Double(AIR_HLOC_FIELD(localiser.early_exit.min_confidence))},
      {"early_exit_batch_size", Int(AIR_HLOC_FIELD(localiser.early_exit.batch_size))},
      {"distinct_similarity", Double(AIR_HLOC_FIELD(localiser.distinct_similarity))},
      {"min_distinct_support", Double(AIR_HLOC_FIELD(localiser.min_distinct_support))},
      {"ambiguity_ratio", Double(AIR_HLOC_FIELD(localiser.ambiguity_ratio))},
      {"ambiguity_min_distance", Double(AIR_HLOC_FIELD(localiser.ambiguity_min_distance))},
      {"ambiguity_min_angle", Double(AIR_HLOC_FIELD(localiser.ambiguity_min_angle))},
      {"min_inliers", Int(AIR_HLOC_FIELD(localiser.min_inliers))},
      {"num_threads", Int(AIR_HLOC_FIELD(localiser.num_threads))},
      {"local_model", StringRef(AIR_HLOC_FIELD(localiser.backends.local_model))},
      {"global_model", StringRef(AIR_HLOC_FIELD(localiser.backends.global_model))},
      {"dnn_backend", StringRef(AIR_HLOC_FIELD(localiser.backends.dnn.backend))},
      {"dnn_target", StringRef(AIR_HLOC_FIELD(localiser.backends.dnn.target))},
  };
  return readers;
}

#undef AIR_HLOC_FIELD

// Keys that belong to others in the node's private namespace (image_transport's choice of
// transport, diagnostic_updater's period): not typos.
bool IsForeignKey(const std::string& key) {
  return key == "image_transport" || key == "diagnostic_period" || key == "use_sim_time";
}

void Require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument(message);
}

}  // namespace

std::vector<std::string> NodeParameterNames() {
  std::vector<std::string> names;
  for (const auto& r : Readers()) names.push_back(r.first);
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
  Require(tf.republish_rate >= 0 && tf.republish_rate <= 1000,
          "parameter ~tf_republish_rate must be in [0, 1000] Hz");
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
  Require(relocalise_timeout > 0 && relocalise_timeout <= 3600,
          "parameter ~relocalise_timeout must be in (0, 3600] s");
  Require(relocalise_max_k >= 1 && relocalise_max_k <= 10000,
          "parameter ~relocalise_max_k must be in [1, 10000]");
  Require(time_jump_threshold > 0 && time_jump_threshold <= 3600,
          "parameter ~time_jump_threshold must be in (0, 3600] s");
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
  std::map<std::string, bool> known;
  for (const auto& r : Readers()) known[r.first] = true;
  if (unknown) {
    for (auto it = params.begin(); it != params.end(); ++it) {
      if (!known.count(it->first) && !IsForeignKey(it->first)) unknown->push_back(it->first);
    }
  }
  for (const auto& r : Readers()) {
    if (!params.hasMember(r.first)) continue;
    std::string message;
    if (!r.second(params[r.first], options, &message)) {
      if (error) *error = "parameter ~" + r.first + ": " + message;
      return false;
    }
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
