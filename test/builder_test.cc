#include "air_hloc/map/builder.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "support/test_scene.h"

namespace air_hloc {
namespace {

MapBuilderOptions FastOptions() {
  MapBuilderOptions options;
  options.sift.max_keypoints = 1024;
  options.vlad.num_clusters = 16;
  options.pairs_per_image = 4;
  return options;
}

class BuilderTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string error;
    images_ = new PosedImageSet;
    ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTrain, images_, &error)) << error;
    depth_map_ = new Map;
    ASSERT_TRUE(BuildMap(FastOptions(), *images_, depth_map_, &error)) << error;
  }
  static void TearDownTestSuite() {
    delete images_;
    delete depth_map_;
  }
  static PosedImageSet* images_;
  static Map* depth_map_;
};
PosedImageSet* BuilderTest::images_ = nullptr;
Map* BuilderTest::depth_map_ = nullptr;

TEST_F(BuilderTest, DepthMapIsConsistent) {
  const Map& map = *depth_map_;
  std::string error;
  EXPECT_TRUE(map.Validate(&error)) << error;
  ASSERT_EQ(map.NumImages(), static_cast<int>(images_->images.size()));
  EXPECT_EQ(map.global_descriptors.rows(), map.NumImages());
  for (int i = 0; i < map.NumImages(); ++i)
    EXPECT_NEAR(map.global_descriptors.row(i).norm(), 1.0, 1e-4);
  // Points are shared: many tracks span several images, and each track's observations
  // reproject onto their keypoints.
  int multi = 0;
  for (const MapPoint& p : map.points3d) multi += p.track_length >= 2;
  EXPECT_GT(multi, 500);
  std::vector<int> seen(map.points3d.size(), 0);
  double worst = 0;
  for (const MapImage& im : map.images) {
    for (int k = 0; k < im.features.size(); ++k) {
      const int64_t id = im.point3d_ids[k];
      if (id == kNoPoint3D) continue;
      ++seen[id];
      const Eigen::Vector3d pc = im.cam_from_world * map.points3d[id].xyz;
      ASSERT_GT(pc.z(), 0);
      const Eigen::Vector2d px = map.cameras[im.camera_id].NormalizedToImage(pc.hnormalized());
      worst =
          std::max(worst, (px - im.features.keypoints.row(k).transpose().cast<double>()).norm());
    }
  }
  EXPECT_LE(worst, FastOptions().triangulation.max_reprojection_error + 1e-6);
  for (size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], map.points3d[i].track_length);
}

TEST_F(BuilderTest, TriangulatedPointsAgreeWithDepth) {
  MapBuilderOptions options = FastOptions();
  options.use_depth = false;
  Map tri;
  std::string error;
  ASSERT_TRUE(BuildMap(options, *images_, &tri, &error)) << error;
  EXPECT_GT(tri.points3d.size(), 1000u);
  // The same keypoints (same extraction) get a triangulated and a depth-lifted point.
  std::vector<double> diffs;
  for (int i = 0; i < tri.NumImages(); ++i) {
    const MapImage& a = tri.images[i];
    const MapImage& b = depth_map_->images[i];
    ASSERT_EQ(a.features.size(), b.features.size());
    for (int k = 0; k < a.features.size(); ++k) {
      if (a.point3d_ids[k] == kNoPoint3D || b.point3d_ids[k] == kNoPoint3D) continue;
      diffs.push_back(
          (tri.points3d[a.point3d_ids[k]].xyz - depth_map_->points3d[b.point3d_ids[k]].xyz).norm());
    }
  }
  ASSERT_GT(diffs.size(), 1000u);
  std::nth_element(diffs.begin(), diffs.begin() + diffs.size() / 2, diffs.end());
  EXPECT_LT(diffs[diffs.size() / 2], 0.03);
}

TEST(BuilderOptionsTest, RejectsBadInput) {
  MapBuilderOptions options = FastOptions();
  options.min_depth = -1;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  Map map;
  std::string error;
  PosedImageSet empty;
  empty.root = "/nonexistent";
  EXPECT_FALSE(BuildMap(FastOptions(), empty, &map, &error));
  EXPECT_NE(error.find("no mapping images"), std::string::npos);
  PosedImageSet missing;
  missing.cameras.push_back(Camera::Pinhole(64, 48, 50, 50, 31.5, 23.5));
  PosedImage im;
  im.name = "a.jpg";
  im.image_path = "/nonexistent/a.jpg";
  im.has_pose = true;
  missing.images.push_back(im);
  EXPECT_FALSE(BuildMap(FastOptions(), missing, &map, &error));
  EXPECT_NE(error.find("/nonexistent/a.jpg"), std::string::npos);
}

}  // namespace
}  // namespace air_hloc
