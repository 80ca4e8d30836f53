// The node's parameters: everything the core exposes plus map, frames and rates. Read from
// the private namespace (loaded from config/air_hloc.yaml by the launch files) and checked
// once at start-up, so that a bad value stops the node with one clear line.
#pragma once

#include <ros/node_handle.h>
#include <xmlrpcpp/XmlRpcValue.h>

#include <string>
#include <vector>

#include "air_hloc/localiser.h"
#include "air_hloc/options/option_registry.h"
#include "air_hloc/ros/tf_bridge.h"

namespace air_hloc {

struct NodeOptions {
  // Map file written by air_hloc_build_map (required).
  std::string map_path;
  // Memory-map the map (map_file.h MapLoadOptions): start-up time and resident memory do
  // not grow with the map's features, and several nodes share one copy in the page cache.
  bool map_mmap = true;
  // CRC over the whole map file at start-up; false: a mapped load reads only the small
  // sections and the keypoints and 3D ids (about 12 ms for a 600-image map), but a corrupted
  // descriptor goes unnoticed. A truncated or structurally damaged file fails either way.
  bool map_verify_checksum = true;
  // REP-105 frames, rates and the gating of map->odom corrections: the tf bridge's own
  // options (tf_bridge.h), read from map_frame, odom_frame, publish_tf,
  // transform_tolerance, tf_timeout, tf_republish_rate, correction_blend_time and the gate's
  // parameters (correction_dof, gate_probability, correction_agreement_frames,
  // first_correction_confidence, vio_drift_rate, vio_rotation_drift_rate,
  // gate_min_position_sigma, gate_min_rotation_sigma_deg).
  TfBridgeOptions tf;
  // ~pose is map_from_base for this frame (base_from_camera from tf at the image stamp), as
  // robot_localization, amcl and rviz read a PoseWithCovarianceStamped; empty: the camera's
  // own frame (~result always carries the camera pose). `initialpose` (rviz's 2D Pose
  // Estimate) is a pose of this frame.
  std::string base_frame = "base_link";
  // Localise at most this often, by image stamp; 0: as fast as the pipeline goes.
  double max_rate = 0.0;  // Hz
  // Skip hard queries (after retrieval, before matching) while the VIO is healthy: odom->
  // camera is available and the last correction is younger than skip_hard_max_age. The
  // paper's suggestion: hard queries cost the most and fail the most, and VIO bridges them.
  bool skip_hard_queries = false;
  double skip_hard_max_age = 5.0;  // s
  // Retrieval re-ranked by the camera pose that the correction and the VIO predict
  // (PriorRetrievalOptions): on while the VIO is healthy (as for skip_hard_queries), and
  // fewer than prior_max_failures frames in a row failed; otherwise retrieval is global,
  // so that a lost robot relocalises. ~relocalise calls always retrieve globally. The same
  // prediction, under the same conditions, is also given to the localiser for
  // trust_prior_support, re-ranking or not. With that support on, re-ranking gained recall
  // far from the mapping path and lost none near it; without it the map's trust model,
  // calibrated on global retrieval, rejected more correct poses (docs/benchmarks.md 12, 14).
  bool prior_retrieval = true;
  int prior_max_failures = 3;
  // ~relocalise with an empty image waits this long for the next frame.
  double relocalise_timeout = 5.0;  // s
  // Largest k a ~relocalise call may ask for (a larger one is refused; k above the map's
  // images is clamped to them): each retrieved image may be matched.
  int relocalise_max_k = 100;
  // An image stamp more than this before the newest one is a jump of the clock back (a
  // looping bag, a restarted camera): the tf buffer and the correction are cleared. Smaller
  // steps back (jitter, two publishers) are only not localised out of order.
  double time_jump_threshold = 1.0;  // s
  // ~map_points (latched, for rviz) carries at most this many of the map's 3D points, an
  // even subsample; 0: not published.
  int map_points_max = 50000;
  // Depth (m) of the camera frustums on ~map_cameras; 0: not published.
  double map_camera_scale = 0.2;
  // AIR threshold preset applied before gamma_low/gamma_high ("", "netvlad",
  // "netvlad_aachen", "eigenplaces").
  std::string preset;
  // The core pipeline's options (feature extraction settings come from the map).
  LocaliserOptions localiser;

  // Throws std::invalid_argument with a message naming the parameter.
  void Check() const;
};

// Fills options from a parameter struct (the private namespace as one XmlRpc value), keeping
// defaults for absent keys. False with a message naming the parameter for a wrong type or an
// unknown enum value; names of keys it does not know are added to *unknown. Does not call
// Check().
bool NodeOptionsFromXmlRpc(const XmlRpc::XmlRpcValue& params, NodeOptions* options,
                           std::vector<std::string>* unknown, std::string* error);

// Reads the node handle's namespace (the private one), warns once about unknown keys and
// runs Check(). False with one line in *error.
bool LoadNodeOptions(const ros::NodeHandle& private_nh, NodeOptions* options, std::string* error);

// Binds every parameter of the node to *options (the option registry's node entries: the
// node's own, the map loading's and the localiser's). options must outlive the registry.
void RegisterNodeOptions(NodeOptions* options, OptionRegistry* registry);

// Every parameter the node reads, for documentation checks.
std::vector<std::string> NodeParameterNames();

}  // namespace air_hloc
