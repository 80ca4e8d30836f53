// air_hloc_node: the standalone node. LocaliserNode::Start does the work it shares with the
// nodelet (options, map, node); any start-up problem ends the node with one ROS_FATAL line
// and exit code 1.
#include <ros/ros.h>

#include <memory>
#include <string>

#include "air_hloc/ros/node.h"

int main(int argc, char** argv) {
  ros::init(argc, argv, "air_hloc");
  // Held here, not as temporaries: when the last NodeHandle goes, roscpp shuts down, and a
  // ROS_FATAL after that prints nothing.
  ros::NodeHandle nh;
  ros::NodeHandle private_nh("~");
  std::string error;
  std::unique_ptr<air_hloc::LocaliserNode> node =
      air_hloc::LocaliserNode::Start(nh, private_nh, &error);
  if (!node) {
    ROS_FATAL("air_hloc: %s", error.c_str());
    return 1;
  }
  // Several threads: image callbacks must keep flowing while timers run.
  ros::AsyncSpinner spinner(2);
  spinner.start();
  ros::waitForShutdown();
  return 0;
}
