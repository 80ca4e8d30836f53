#include "air_hloc/sim/scene_generator.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>

#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/util/file_util.h"
#include "support/temp_dir.h"

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

using testing::TempDir;

// FNV-1a of every file, keyed by path relative to root.
std::map<std::string, uint64_t> HashTree(const std::string& root) {
  std::map<std::string, uint64_t> hashes;
  for (const auto& entry : fs::recursive_directory_iterator(root)) {
    if (!entry.is_regular_file()) continue;
    std::string bytes, error;
    EXPECT_TRUE(ReadFileToString(entry.path().string(), &bytes, &error)) << error;
    uint64_t h = 1469598103934665603ULL;
    for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ULL;
    hashes[fs::relative(entry.path(), root).string()] = h;
  }
  return hashes;
}

SceneGeneratorOptions SmallOptions() {
  SceneGeneratorOptions o;
  o.seed = 5;
  o.width = 320;
  o.height = 240;
  o.focal = 262.5;
  o.num_db_sequences = 2;
  o.db_frames_per_sequence = 12;
  o.num_query_sequences = 1;
  o.query_frames_per_sequence = 6;
  o.room_x = 6;
  o.room_y = 5;
  o.room_z = 2.8;
  o.num_boxes = 3;
  o.hard_query_fraction = 0.34;  // 2 of 6
  return o;
}

// Depth (m) along the optical axis where the ray through pixel (x, y) leaves the empty room.
double RoomDepth(const SceneGeneratorOptions& o, const Camera& camera, const PosedImage& image,
                 double x, double y) {
  const Rigid3d world_from_cam = image.cam_from_world.Inverse();
  const Eigen::Vector3d d_cam((x - camera.PrincipalX()) / camera.FocalX(),
                              (y - camera.PrincipalY()) / camera.FocalY(), 1.0);
  const Eigen::Vector3d d = world_from_cam.rotation * d_cam;
  const Eigen::Vector3d origin = world_from_cam.translation;
  const double size[3] = {o.room_x, o.room_y, o.room_z};
  double t = 1e30;
  for (int a = 0; a < 3; ++a) {
    if (std::abs(d[a]) < 1e-12) continue;
    t = std::min(t, ((d[a] > 0 ? size[a] : 0.0) - origin[a]) / d[a]);
  }
  return t;  // d_cam has z = 1, so the ray parameter is the depth
}

class SceneGeneratorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_FALSE(dir_->path().empty());
    std::string error;
    ASSERT_TRUE(GenerateScene(SmallOptions(), dir_->path() + "/a", &error)) << error;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Root() { return dir_->path() + "/a"; }

  static TempDir* dir_;
};

TempDir* SceneGeneratorTest::dir_ = nullptr;

TEST_F(SceneGeneratorTest, ReadsBackAsSevenScenes) {
  const SceneGeneratorOptions o = SmallOptions();
  PosedImageSet train, test;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(Root(), Split::kTrain, &train, &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(Root(), Split::kTest, &test, &error)) << error;
  ASSERT_EQ(train.images.size(), 24u);
  ASSERT_EQ(test.images.size(), 6u);
  const Camera& camera = train.cameras[0];
  EXPECT_EQ(camera.width, 320);
  EXPECT_EQ(camera.height, 240);
  EXPECT_DOUBLE_EQ(camera.FocalX(), 262.5);
  EXPECT_DOUBLE_EQ(camera.PrincipalX(), 159.5);
  EXPECT_DOUBLE_EQ(camera.PrincipalY(), 119.5);
  EXPECT_EQ(train.images[0].name, "seq-01/frame-000000.color.jpg");
  EXPECT_EQ(test.images[0].name, "seq-03/frame-000000.color.jpg");

  for (const PosedImage& image : train.images) {
    EXPECT_TRUE(image.has_pose);
    EXPECT_FALSE(image.depth_path.empty()) << image.name;
    // Cameras stay inside the room at about head height.
    const Eigen::Vector3d c = image.cam_from_world.Inverse().translation;
    EXPECT_GT(c.x(), 0.5);
    EXPECT_LT(c.x(), o.room_x - 0.5);
    EXPECT_GT(c.y(), 0.5);
    EXPECT_LT(c.y(), o.room_y - 0.5);
    EXPECT_NEAR(c.z(), 1.5, 0.3);
  }
  int hard = 0;
  for (const PosedImage& image : test.images) {
    EXPECT_TRUE(image.has_pose);
    EXPECT_TRUE(image.depth_path.empty());
    EXPECT_TRUE(image.condition == "day" || image.condition == "night" || image.condition == "blur")
        << image.condition;
    if (image.condition != "day") ++hard;
    // The recorded distance is the distance to the nearest mapping camera.
    double nearest = 1e30;
    const Eigen::Vector3d c = image.cam_from_world.Inverse().translation;
    for (const PosedImage& db : train.images) {
      nearest = std::min(nearest, (db.cam_from_world.Inverse().translation - c).norm());
    }
    EXPECT_NEAR(image.distance_to_map_m, nearest, 1e-3);
    EXPECT_GT(image.distance_to_map_m, 0.0);
  }
  EXPECT_EQ(hard, 2);

  const cv::Mat img = cv::imread(train.images[0].image_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 320);
  EXPECT_EQ(img.rows, 240);
  cv::Scalar mean, stddev;
  cv::meanStdDev(img, mean, stddev);
  EXPECT_GT(stddev[0], 15.0);  // textured, not flat
  const cv::Mat depth = cv::imread(train.images[0].depth_path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_16U);
  EXPECT_EQ(depth.cols, 160);
  EXPECT_EQ(depth.rows, 120);
}

TEST_F(SceneGeneratorTest, DepthAgreesWithRayGeometry) {
  const SceneGeneratorOptions o = SmallOptions();
  PosedImageSet train;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(Root(), Split::kTrain, &train, &error)) << error;
  const Camera& camera = train.cameras[0];
  int equal = 0, total = 0;
  for (int i = 0; i < static_cast<int>(train.images.size()); i += 5) {
    const PosedImage& image = train.images[i];
    const cv::Mat depth = cv::imread(image.depth_path, cv::IMREAD_UNCHANGED);
    ASSERT_EQ(depth.type(), CV_16U);
    for (int v = 0; v < depth.rows; v += 3) {
      for (int u = 0; u < depth.cols; u += 3) {
        // Half resolution: depth pixel (u, v) is image pixel (2u, 2v).
        const double room_mm = RoomDepth(o, camera, image, 2 * u, 2 * v) * 1000.0;
        const double mm = depth.at<uint16_t>(v, u);
        ASSERT_GT(mm, 0);
        // Boxes can only bring surfaces closer than the walls.
        ASSERT_LE(mm, room_mm + 1.0) << image.name << " " << u << "," << v;
        if (std::abs(mm - room_mm) <= 1.0) ++equal;
        ++total;
      }
    }
  }
  // Most of each view is walls and floor.
  EXPECT_GT(equal, total / 2);
}

TEST_F(SceneGeneratorTest, ConsecutiveFramesMatchConsistentlyWithPosesAndDepth) {
  // SIFT matches between neighbouring mapping frames must agree with the written poses,
  // intrinsics and depth: this checks all three conventions and that the textures work.
  PosedImageSet train;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(Root(), Split::kTrain, &train, &error)) << error;
  const Camera& camera = train.cameras[0];
  const Eigen::Matrix3d K = camera.K();
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(0, 3, 0.02);
  cv::BFMatcher matcher(cv::NORM_L2);
  for (int i : {0, 13}) {
    const PosedImage& a = train.images[i];
    const PosedImage& b = train.images[i + 1];
    const cv::Mat img_a = cv::imread(a.image_path, cv::IMREAD_GRAYSCALE);
    const cv::Mat img_b = cv::imread(b.image_path, cv::IMREAD_GRAYSCALE);
    const cv::Mat depth_a = cv::imread(a.depth_path, cv::IMREAD_UNCHANGED);
    std::vector<cv::KeyPoint> kp_a, kp_b;
    cv::Mat desc_a, desc_b;
    sift->detectAndCompute(img_a, cv::noArray(), kp_a, desc_a);
    sift->detectAndCompute(img_b, cv::noArray(), kp_b, desc_b);
    EXPECT_GT(kp_a.size(), 300u) << a.name;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(desc_a, desc_b, knn, 2);
    int matches = 0, consistent = 0;
    const Rigid3d b_from_a = b.cam_from_world * a.cam_from_world.Inverse();
    for (const auto& m : knn) {
      if (m.size() < 2 || m[0].distance > 0.8f * m[1].distance) continue;
      const cv::Point2f pa = kp_a[m[0].queryIdx].pt;
      const cv::Point2f pb = kp_b[m[0].trainIdx].pt;
      const int u = std::min(depth_a.cols - 1, static_cast<int>(std::lround(pa.x / 2)));
      const int v = std::min(depth_a.rows - 1, static_cast<int>(std::lround(pa.y / 2)));
      const double z = depth_a.at<uint16_t>(v, u) / 1000.0;
      const Eigen::Vector3d p_a = z * K.inverse() * Eigen::Vector3d(pa.x, pa.y, 1);
      const Eigen::Vector3d p_b = b_from_a * p_a;
      if (p_b.z() <= 0) continue;
      const Eigen::Vector3d proj = K * (p_b / p_b.z());
      ++matches;
      if ((proj.head<2>() - Eigen::Vector2d(pb.x, pb.y)).norm() < 3.0) ++consistent;
    }
    EXPECT_GT(matches, 60) << a.name << " -> " << b.name;
    EXPECT_GT(consistent, 0.7 * matches) << a.name << " -> " << b.name;
  }
}

TEST_F(SceneGeneratorTest, DeterministicForASeed) {
  std::string error;
  const std::string again = dir_->path() + "/again";
  ASSERT_TRUE(GenerateScene(SmallOptions(), again, &error)) << error;
  const auto first = HashTree(Root());
  const auto second = HashTree(again);
  EXPECT_EQ(first.size(), 5u + 24u * 3u + 6u * 2u);  // metadata, mapping and query frames
  EXPECT_EQ(first, second);
}

TEST(SceneGeneratorOptionsTest, DifferentSeedsDifferAndEmptyRoomDepthIsExact) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  SceneGeneratorOptions o = SmallOptions();
  o.num_db_sequences = 1;
  o.db_frames_per_sequence = 2;
  o.query_frames_per_sequence = 1;
  o.num_boxes = 0;
  o.half_resolution_depth = false;
  std::string error;
  ASSERT_TRUE(GenerateScene(o, dir.path() + "/s1", &error)) << error;
  o.seed = 6;
  ASSERT_TRUE(GenerateScene(o, dir.path() + "/s2", &error)) << error;
  const auto h1 = HashTree(dir.path() + "/s1");
  const auto h2 = HashTree(dir.path() + "/s2");
  EXPECT_NE(h1.at("seq-01/frame-000000.color.jpg"), h2.at("seq-01/frame-000000.color.jpg"));
  EXPECT_NE(h1.at("seq-01/frame-000000.pose.txt"), h2.at("seq-01/frame-000000.pose.txt"));

  // Without boxes every full-resolution depth pixel is the room's.
  PosedImageSet train;
  ASSERT_TRUE(ReadSevenScenes(dir.path() + "/s2", Split::kTrain, &train, &error)) << error;
  const cv::Mat depth = cv::imread(train.images[1].depth_path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.cols, 320);
  ASSERT_EQ(depth.rows, 240);
  double worst = 0;
  for (int v = 0; v < depth.rows; v += 7) {
    for (int u = 0; u < depth.cols; u += 7) {
      const double room_mm = RoomDepth(o, train.cameras[0], train.images[1], u, v) * 1000.0;
      worst = std::max(worst, std::abs(depth.at<uint16_t>(v, u) - room_mm));
    }
  }
  EXPECT_LE(worst, 0.51);  // rounding to whole millimetres

  // A smaller scene written over a larger one keeps no stale frames.
  o.db_frames_per_sequence = 1;
  ASSERT_TRUE(GenerateScene(o, dir.path() + "/s2", &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(dir.path() + "/s2", Split::kTrain, &train, &error)) << error;
  EXPECT_EQ(train.images.size(), 1u);
  EXPECT_FALSE(fs::exists(dir.path() + "/s2/seq-01/frame-000001.pose.txt"));
}

TEST_F(SceneGeneratorTest, WritesAnHlocQueryListOfTheTestFrames) {
  std::vector<QueryEntry> list;
  PosedImageSet test;
  std::string error;
  ASSERT_TRUE(ReadQueryList(Root() + "/queries_with_intrinsics.txt", &list, &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(Root(), Split::kTest, &test, &error)) << error;
  ASSERT_EQ(list.size(), test.images.size());
  for (size_t i = 0; i < list.size(); ++i) {
    EXPECT_EQ(list[i].name, test.images[i].name);
    EXPECT_EQ(list[i].camera.model, CameraModel::kPinhole);
    EXPECT_EQ(list[i].camera.params, test.cameras[test.images[i].camera_id].params);
  }
}

// A fisheye query camera: the list carries its model, and the frames are rendered through
// it (black outside the image circle, textured inside).
TEST(SceneGeneratorOptionsTest, RendersQueriesThroughAFisheyeModel) {
  SceneGeneratorOptions o = SmallOptions();
  o.db_frames_per_sequence = 2;
  o.query_frames_per_sequence = 2;
  o.hard_query_fraction = 0;
  o.query_model = "OPENCV_FISHEYE";
  o.query_focal = 80;  // image circle of radius 80 * pi / 2 = 126 px: the corners are black
  o.query_distortion = {0.02, -0.01, 0, 0};
  TempDir dir;
  std::string error;
  ASSERT_TRUE(GenerateScene(o, dir.path(), &error)) << error;
  std::vector<QueryEntry> list;
  ASSERT_TRUE(ReadQueryList(dir.path() + "/queries_with_intrinsics.txt", &list, &error)) << error;
  ASSERT_EQ(list.size(), 2u);
  const Camera& camera = list[0].camera;
  EXPECT_EQ(camera.model, CameraModel::kOpenCVFisheye);
  EXPECT_EQ(camera.params, (std::vector<double>{80, 80, 159.5, 119.5, 0.02, -0.01, 0, 0}));
  const cv::Mat img = cv::imread(dir.path() + "/" + list[0].name, cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(img.cols, 320);
  EXPECT_LT(img.at<uint8_t>(2, 2), 8);  // corner: no ray
  EXPECT_LT(img.at<uint8_t>(237, 317), 8);
  cv::Scalar mean, stddev;
  cv::meanStdDev(img(cv::Rect(110, 70, 100, 100)), mean, stddev);
  EXPECT_GT(stddev[0], 10.0);  // textured inside the circle
  // The mapping frames stay pinhole.
  PosedImageSet train;
  ASSERT_TRUE(ReadSevenScenes(dir.path(), Split::kTrain, &train, &error)) << error;
  EXPECT_EQ(train.cameras[0].model, CameraModel::kPinhole);
}

// Wide-baseline queries: every one lies about the offset from its nearest mapping camera,
// travels the other way round than that camera's sequence, and looks elsewhere.
TEST(SceneGeneratorOptionsTest, WideBaselineQueriesRunTheOffsetOffTheMappingPaths) {
  SceneGeneratorOptions o = SmallOptions();
  o.width = 64;  // only the poses matter here
  o.height = 48;
  o.focal = 52.5;
  o.room_x = 12;
  o.room_y = 10;
  o.db_frames_per_sequence = 30;
  o.query_frames_per_sequence = 10;
  o.hard_query_fraction = 0;
  o.query_path_offset_m = 1.2;
  TempDir dir;
  std::string error;
  ASSERT_TRUE(GenerateScene(o, dir.path(), &error)) << error;
  PosedImageSet train, test;
  ASSERT_TRUE(ReadSevenScenes(dir.path(), Split::kTrain, &train, &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(dir.path(), Split::kTest, &test, &error)) << error;
  ASSERT_EQ(test.images.size(), 10u);
  auto centre = [](const PosedImage& im) { return im.cam_from_world.Inverse().translation; };
  auto axis = [](const PosedImage& im) {
    return Eigen::Vector3d(im.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ());
  };
  double mean_angle = 0;
  for (size_t q = 0; q < test.images.size(); ++q) {
    const PosedImage& query = test.images[q];
    size_t nearest = 0;
    for (size_t i = 1; i < train.images.size(); ++i) {
      if ((centre(train.images[i]) - centre(query)).norm() <
          (centre(train.images[nearest]) - centre(query)).norm())
        nearest = i;
    }
    const double distance = (centre(train.images[nearest]) - centre(query)).norm();
    EXPECT_NEAR(query.distance_to_map_m, distance, 1e-3);
    // The offset along the loop's normal; the mapping frames' spacing and the heights add.
    EXPECT_GE(distance, 0.95 * o.query_path_offset_m) << query.name;
    EXPECT_LE(distance, o.query_path_offset_m + 0.45) << query.name;
    // Travel: the query's step and its nearest mapping camera's step point apart.
    const PosedImage& next_query = test.images[std::min(q + 1, test.images.size() - 1)];
    const PosedImage& prev_query = test.images[q == 0 ? 0 : q - 1];
    const size_t seq_start = nearest - nearest % o.db_frames_per_sequence;
    const size_t next_db = seq_start + (nearest + 1 - seq_start) % o.db_frames_per_sequence;
    const Eigen::Vector3d query_step = centre(next_query) - centre(prev_query);
    const Eigen::Vector3d db_step = centre(train.images[next_db]) - centre(train.images[nearest]);
    EXPECT_LT(query_step.dot(db_step), 0) << query.name;
    mean_angle += std::acos(std::clamp(axis(query).dot(axis(train.images[nearest])), -1.0, 1.0));
  }
  mean_angle *= 180 / M_PI / test.images.size();
  EXPECT_GT(mean_angle, 45.0);
  std::printf("mean angle to the nearest mapping camera's axis: %.1f deg\n", mean_angle);
  // The default keeps queries near the paths.
  double max_default = 0;
  o.query_path_offset_m = 0;
  TempDir near_dir;
  ASSERT_TRUE(GenerateScene(o, near_dir.path(), &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(near_dir.path(), Split::kTest, &test, &error)) << error;
  for (const PosedImage& query : test.images)
    max_default = std::max(max_default, query.distance_to_map_m);
  EXPECT_LT(max_default, 0.75);
}

TEST(SceneGeneratorOptionsTest, RejectsBadOptions) {
  SceneGeneratorOptions o;
  EXPECT_NO_THROW(o.Check());
  std::vector<SceneGeneratorOptions> bad(13, o);
  bad[0].width = 0;
  bad[1].focal = -1;
  bad[2].num_db_sequences = 0;
  bad[3].room_x = 2;
  bad[4].room_z = 1;
  bad[5].hard_query_fraction = 1.5;
  bad[6].num_boxes = -1;
  bad[7].num_query_sequences = 99;
  bad[8].query_model = "FISHEYE";         // not a model name
  bad[9].query_model = "OPENCV_FISHEYE";  // takes k1-k4
  bad[9].query_distortion = {0.1, 0.0};
  bad[10].query_focal = -300;
  bad[11].query_path_offset_m = -1;
  bad[12].query_path_offset_m = 2.5;  // no room left in the default 8 x 6 m room
  for (const SceneGeneratorOptions& b : bad) {
    EXPECT_THROW(b.Check(), std::invalid_argument);
    std::string error;
    EXPECT_FALSE(GenerateScene(b, "/tmp/air_hloc_should_not_exist", &error));
    EXPECT_FALSE(error.empty());
  }
  EXPECT_FALSE(fs::exists("/tmp/air_hloc_should_not_exist"));
  std::string error;
  EXPECT_FALSE(GenerateScene(o, "/proc/air_hloc_cannot_write_here", &error));
  EXPECT_FALSE(error.empty());
}

}  // namespace
}  // namespace air_hloc
