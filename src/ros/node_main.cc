// air_hloc_node: loads the options and the map, then hands over to LocaliserNode. Any
// start-up problem ends the node with one ROS_FATAL line and exit code 1.
#include <ros/ros.h>

#include <exception>
#include <memory>
#include <string>

#include "air_hloc/map/map_file.h"
#include "air_hloc/ros/node.h"
#include "air_hloc/ros/node_options.h"
#include "air_hloc/util/timer.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "air_hloc");
  ros::NodeHandle nh;
  ros::NodeHandle private_nh("~");

  air_hloc::NodeOptions options;
  std::string error;
  if (!air_hloc::LoadNodeOptions(private_nh, &options, &error)) {
    ROS_FATAL("air_hloc: %s", error.c_str());
    return 1;
  }

  auto map = std::make_shared<air_hloc::Map>();
  air_hloc::MapLoadOptions load_options;
  load_options.memory_map = options.map_mmap;
  load_options.verify_checksum = options.map_verify_checksum;
  air_hloc::Timer timer;
  try {
    // ReadMap validates the map it returns.
    if (!air_hloc::ReadMap(options.map_path, load_options, map.get(), &error)) {
      ROS_FATAL("air_hloc: cannot load the map: %s", error.c_str());
      return 1;
    }
  } catch (const std::exception& e) {  // e.g. std::bad_alloc on a huge corrupt size field
    ROS_FATAL("air_hloc: cannot load the map %s: %s", options.map_path.c_str(), e.what());
    return 1;
  }
  const double load_ms = timer.ElapsedMs();
  if (map->IsMemoryMapped() && !map->mapped_features->unguarded_reason.empty()) {
    ROS_WARN(
        "air_hloc: the mapped map %s is not protected against an in-place overwrite (%s): "
        "replace it by rename only, or set ~map_mmap false",
        options.map_path.c_str(), map->mapped_features->unguarded_reason.c_str());
  }

  std::unique_ptr<air_hloc::LocaliserNode> node;
  try {
    node = std::make_unique<air_hloc::LocaliserNode>(nh, private_nh, options, map);
  } catch (const std::exception& e) {
    ROS_FATAL("air_hloc: cannot start: %s", e.what());
    return 1;
  }
  ROS_INFO(
      "air_hloc: map %s (%d images, %zu points) loaded in %.0f ms (%s, checksum %s); "
      "localising images from %s",
      options.map_path.c_str(), map->NumImages(), map->points3d.size(), load_ms,
      map->IsMemoryMapped() ? "memory-mapped" : "copied",
      load_options.verify_checksum ? "verified" : "not verified", nh.resolveName("image").c_str());

  // Several threads: image callbacks must keep flowing while timers run.
  ros::AsyncSpinner spinner(2);
  spinner.start();
  ros::waitForShutdown();
  return 0;
}
