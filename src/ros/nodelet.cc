// air_hloc/AirHlocNodelet: LocaliserNode in a nodelet manager, so that a camera driver
// nodelet in the same manager hands its images over as shared pointers, without a copy or
// serialisation (Jetson camera pipelines run this way). Same parameters, topics and
// services as air_hloc_node, started by the same LocaliserNode::Start.
#include <nodelet/nodelet.h>

#include <memory>
#include <pluginlib/class_list_macros.hpp>
#include <string>

#include "air_hloc/ros/node.h"

namespace air_hloc {

class AirHlocNodelet : public nodelet::Nodelet {
 private:
  void onInit() override {
    // Multi-threaded handles: the manager's worker threads run the callbacks, so image
    // callbacks keep flowing while timers and the quick services run.
    std::string error;
    node_ = LocaliserNode::Start(getMTNodeHandle(), getMTPrivateNodeHandle(), &error);
    if (!node_) {
      // A nodelet cannot end its manager; it says why and does nothing.
      NODELET_FATAL("air_hloc: %s", error.c_str());
    }
  }

  std::unique_ptr<LocaliserNode> node_;
};

}  // namespace air_hloc

PLUGINLIB_EXPORT_CLASS(air_hloc::AirHlocNodelet, nodelet::Nodelet)
