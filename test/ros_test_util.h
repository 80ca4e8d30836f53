// Helpers shared by the rostest checker nodes: fixture images and waiting on conditions.
#pragma once

#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/ros/msg_conversion.h"

namespace air_hloc {
namespace test {

struct FixtureFrame {
  sensor_msgs::Image image;
  sensor_msgs::CameraInfo camera_info;
  Rigid3d map_from_camera;  // ground truth
  cv::Mat mat;
};

// The index-th query frame of a 7-Scenes dataset as ROS messages (frame "camera_optical").
inline bool LoadQueryFrame(const std::string& dataset, int index, FixtureFrame* frame,
                           std::string* error) {
  PosedImageSet set;
  if (!ReadSevenScenes(dataset, Split::kTest, &set, error)) return false;
  if (index < 0 || index >= static_cast<int>(set.images.size())) {
    *error = "no query frame " + std::to_string(index) + " in " + dataset;
    return false;
  }
  const PosedImage& posed = set.images[index];
  frame->mat = cv::imread(posed.image_path, cv::IMREAD_COLOR);
  if (frame->mat.empty()) {
    *error = "cannot read " + posed.image_path;
    return false;
  }
  frame->image = MatToImage(frame->mat, "camera_optical");
  frame->camera_info = CameraInfoFromCamera(set.cameras[posed.camera_id]);
  frame->camera_info.header.frame_id = "camera_optical";
  frame->map_from_camera = posed.cam_from_world.Inverse();
  return true;
}

// Polls `done` (wall clock) until it holds or timeout_s pass.
inline bool WaitFor(const std::function<bool()>& done, double timeout_s) {
  const ros::WallTime deadline = ros::WallTime::now() + ros::WallDuration(timeout_s);
  while (ros::ok() && ros::WallTime::now() < deadline) {
    if (done()) return true;
    ros::WallDuration(0.02).sleep();
  }
  return done();
}

}  // namespace test
}  // namespace air_hloc
