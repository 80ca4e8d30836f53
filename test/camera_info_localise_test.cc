// The node's path for distorted cameras: the camera_info a fisheye (equidistant) or a
// rational_polynomial camera driver publishes and the raw sensor_msgs/Image of a query
// rendered through that camera, converted as the node converts them (CameraFromCameraInfo,
// ImageToMat) and localised against a map of pinhole images. The same images with the
// distortion left out of camera_info localise worse.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "air_hloc/geometry/rigid3.h"
#include "air_hloc/localiser.h"
#include "air_hloc/ros/msg_conversion.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

constexpr int kQueries = 6;

SceneGeneratorOptions SceneWithQueryCamera(const std::string& model, double focal,
                                           const std::vector<double>& distortion) {
  SceneGeneratorOptions options = testing::SmallSceneOptions(11);
  options.db_frames_per_sequence = 20;
  options.query_frames_per_sequence = kQueries;
  options.query_model = model;
  options.query_focal = focal;
  options.query_distortion = distortion;
  return options;
}

sensor_msgs::CameraInfo DriverCameraInfo(const SceneGeneratorOptions& scene,
                                         const std::string& distortion_model,
                                         const std::vector<double>& d) {
  sensor_msgs::CameraInfo info;
  info.header.frame_id = "camera_optical";
  info.width = scene.width;
  info.height = scene.height;
  const double f = scene.query_focal > 0 ? scene.query_focal : scene.focal;
  const double cx = (scene.width - 1) / 2.0, cy = (scene.height - 1) / 2.0;
  info.K = {f, 0, cx, 0, f, cy, 0, 0, 1};
  info.distortion_model = distortion_model;
  info.D = d;
  return info;
}

// Queries localised within 5 cm through the node's conversions.
int LocalisedThroughMessages(const Localiser& localiser, const PosedImageSet& queries,
                             const sensor_msgs::CameraInfo& info) {
  Camera camera;
  std::string error;
  EXPECT_TRUE(CameraFromCameraInfo(info, &camera, &error)) << error;
  int good = 0;
  for (const PosedImage& q : queries.images) {
    const sensor_msgs::Image msg = MatToImage(cv::imread(q.image_path), "camera_optical");
    cv::Mat image;
    EXPECT_TRUE(ImageToMat(msg, camera, &image, &error)) << error;
    LocaliseResult r;
    localiser.Localise(image, camera, &r);
    if (r.localised() && PositionErrorMeters(q.cam_from_world, r.pose.cam_from_world) < 0.05) ++good;
  }
  return good;
}

TEST(CameraInfoLocaliseTest, FisheyeAndRationalPolynomialCamerasLocalise) {
  const std::vector<double> fisheye_d = {-0.01, 0.04, -0.04, 0.008};
  const std::vector<double> rational_d = {8.53, 3.96, -0.00017, 0.00029, 0.156, 8.89, 6.26, 0.84};
  const struct {
    SceneGeneratorOptions scene;
    std::string ros_model;
    std::vector<double> d;
  } cameras[] = {
      {SceneWithQueryCamera("OPENCV_FISHEYE", 300, fisheye_d), "equidistant", fisheye_d},
      {SceneWithQueryCamera("FULL_OPENCV", 0, rational_d), "rational_polynomial", rational_d},
  };
  Map map;
  std::unique_ptr<Localiser> localiser;
  for (const auto& c : cameras) {
    SCOPED_TRACE(c.ros_model);
    const std::string dir = testing::MakeTempDir("air_hloc_distorted_");
    std::string error;
    ASSERT_TRUE(GenerateScene(c.scene, dir, &error)) << error;
    // Both scenes have the same (pinhole) mapping frames: one map serves both.
    if (!localiser) {
      PosedImageSet train;
      ASSERT_TRUE(ReadSevenScenes(dir, Split::kTrain, &train, &error)) << error;
      MapBuilderOptions options;
      options.vlad.num_clusters = 16;
      ASSERT_TRUE(BuildMap(options, train, &map, &error)) << error;
      localiser = std::make_unique<Localiser>(map, LocaliserOptions());
    }
    PosedImageSet queries;
    ASSERT_TRUE(ReadSevenScenes(dir, Split::kTest, &queries, &error)) << error;
    ASSERT_EQ(queries.images.size(), static_cast<size_t>(kQueries));
    const int with_model =
        LocalisedThroughMessages(*localiser, queries, DriverCameraInfo(c.scene, c.ros_model, c.d));
    const int as_pinhole =
        LocalisedThroughMessages(*localiser, queries, DriverCameraInfo(c.scene, "plumb_bob", {}));
    std::printf("  %s: %d of %d within 5 cm with the model, %d as a pinhole\n", c.ros_model.c_str(),
                with_model, kQueries, as_pinhole);
    EXPECT_GE(with_model, kQueries - 1);
    EXPECT_LT(as_pinhole, with_model);
  }
}

}  // namespace
}  // namespace air_hloc
