// LocaliserNode's start-up, shared by the standalone node and the nodelet: options, map,
// node, and the choice of image subscription.
#include <algorithm>
#include <exception>
#include <utility>
#include <vector>

#include "air_hloc/map/map_file.h"
#include "air_hloc/ros/node.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {

bool LoadNodeMap(const std::string& path, const NodeOptions& options,
                 std::shared_ptr<const Map>* map, std::string* warning, std::string* error) {
  auto loaded = std::make_shared<Map>();
  MapLoadOptions load_options;
  load_options.memory_map = options.map_mmap;
  load_options.verify_checksum = options.map_verify_checksum;
  try {
    // ReadMap validates the map it returns.
    if (!ReadMap(path, load_options, loaded.get(), error)) return false;
  } catch (const std::exception& e) {  // e.g. std::bad_alloc on a huge corrupt size field
    *error = "cannot load the map " + path + ": " + e.what();
    return false;
  }
  *warning = UnusableTrustModelWarning(loaded->trust);
  if (loaded->IsMemoryMapped() && !loaded->mapped_features->unguarded_reason.empty()) {
    if (!warning->empty()) *warning += "; ";
    *warning += "the mapped map " + path + " is not protected against an in-place overwrite (" +
                loaded->mapped_features->unguarded_reason +
                "): replace it by rename only, or set ~map_mmap false";
  }
  *map = std::move(loaded);
  return true;
}

std::unique_ptr<LocaliserNode> LocaliserNode::Start(ros::NodeHandle nh, ros::NodeHandle private_nh,
                                                    std::string* error) {
  NodeOptions options;
  if (!LoadNodeOptions(private_nh, &options, error)) return nullptr;
  Timer timer;
  std::shared_ptr<const Map> map;
  std::string warning;
  if (!LoadNodeMap(options.map_path, options, &map, &warning, error)) {
    *error = "cannot load the map: " + *error;
    return nullptr;
  }
  const double load_ms = timer.ElapsedMs();
  if (!warning.empty()) ROS_WARN("air_hloc: %s", warning.c_str());
  std::unique_ptr<LocaliserNode> node;
  try {
    node = std::make_unique<LocaliserNode>(nh, private_nh, options, map);
  } catch (const std::exception& e) {
    *error = std::string("cannot start: ") + e.what();
    return nullptr;
  }
  ROS_INFO(
      "air_hloc: map %s (%d images, %zu points) loaded in %.0f ms (%s, checksum %s); "
      "localising images from %s",
      options.map_path.c_str(), map->NumImages(), map->points3d.size(), load_ms,
      map->IsMemoryMapped() ? "memory-mapped" : "copied",
      options.map_verify_checksum ? "verified" : "not verified", node->ImageTopic().c_str());
  return node;
}

bool LocaliserNode::DecodeCompressedHere() const {
  // ~image_transport picks the transport, as image_transport does. Debian ships no plugin
  // for compressed images, the most common kind in robot bags: without one, the node
  // subscribes to <image>/compressed itself.
  std::string transport;
  private_nh_.param<std::string>("image_transport", transport, "raw");
  const std::vector<std::string> loadable = image_transport_.getLoadableTransports();
  const bool has_plugin =
      std::find(loadable.begin(), loadable.end(), "image_transport/" + transport) != loadable.end();
  if (has_plugin) return false;
  if (transport == "compressed") return true;
  std::string names;
  for (const std::string& t : loadable) names += (names.empty() ? "" : ", ") + t;
  throw std::invalid_argument("parameter ~image_transport: no plugin for '" + transport +
                              "' (installed: " + names + "; 'compressed' works without one)");
}

void LocaliserNode::SubscribeImages(bool decode_compressed) {
  if (decode_compressed) {
    compressed_sub_ = nh_.subscribe(nh_.resolveName("image") + "/compressed", 1,
                                    &LocaliserNode::CompressedImageCallback, this,
                                    ros::TransportHints().tcpNoDelay());
    ROS_INFO("air_hloc: no image_transport plugin for compressed images: decoding %s with OpenCV",
             compressed_sub_.getTopic().c_str());
    return;
  }
  image_sub_ = image_transport_.subscribe(
      "image", 1, &LocaliserNode::ImageCallback, this,
      image_transport::TransportHints("raw", ros::TransportHints().tcpNoDelay(), private_nh_));
}

std::string LocaliserNode::ImageTopic() const {
  return compressed_sub_ ? compressed_sub_.getTopic() : image_sub_.getTopic();
}

}  // namespace air_hloc
