// The Cambridge Landmarks reader: the generated scene rewritten in Cambridge's layout
// (PNG frames, split files, a VisualSFM model with .jpg names) must read back as the same
// poses and cameras as its 7-Scenes original, and localise as well.
#include "air_hloc/dataset/cambridge.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/dataset/dataset.h"
#include "support/scene_recall.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// "seqN/frameXXXXX" for the i-th image of a split, as Cambridge names its frames.
std::string FrameStem(int sequence, int index) {
  char name[64];
  std::snprintf(name, sizeof(name), "seq%d/frame%05d", sequence, index + 1);
  return name;
}

// The NVM line of a camera: world-to-camera quaternion and the camera centre.
std::string NvmLine(const std::string& name, double focal, const Rigid3d& cam_from_world) {
  const Eigen::Quaterniond& q = cam_from_world.rotation;
  const Eigen::Vector3d centre = cam_from_world.Inverse().translation;
  char line[512];
  std::snprintf(line, sizeof(line), "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g 0 0\n",
                name.c_str(), focal, q.w(), q.x(), q.y(), q.z(), centre.x(), centre.y(),
                centre.z());
  return line;
}

// Rewrites a 7-Scenes split into Cambridge files under root; returns the split file's text
// and appends the NVM lines. The split file's pose columns are deliberately nonsense: the
// reader must take poses from the model only.
std::string WriteSplit(const PosedImageSet& set, int sequence, const std::string& root,
                       std::string* nvm_lines, int* nvm_count) {
  std::string text = "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n";
  std::filesystem::create_directories(root + "/seq" + std::to_string(sequence));
  for (size_t i = 0; i < set.images.size(); ++i) {
    const std::string stem = FrameStem(sequence, static_cast<int>(i));
    cv::imwrite(root + "/" + stem + ".png", cv::imread(set.images[i].image_path));
    text += stem + ".png 9 9 9 1 0 0 0\n";
    *nvm_lines += NvmLine(stem + ".jpg", set.cameras[set.images[i].camera_id].FocalX(),
                          set.images[i].cam_from_world);
    ++*nvm_count;
  }
  return text;
}

class CambridgeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    std::string error;
    ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTrain, &train_, &error)) << error;
    ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTest, &test_, &error)) << error;
    root_ = testing::MakeTempDir("air_hloc_cambridge_");
    std::string nvm;
    int count = 0;
    WriteText(root_ + "/dataset_train.txt", WriteSplit(train_, 1, root_, &nvm, &count));
    WriteText(root_ + "/dataset_test.txt", WriteSplit(test_, 2, root_, &nvm, &count));
    WriteText(root_ + "/reconstruction.nvm",
              "NVM_V3\n\n" + std::to_string(count) + "\n" + nvm + "\n0\n");
  }

  static PosedImageSet train_, test_;
  static std::string root_;
};
PosedImageSet CambridgeTest::train_, CambridgeTest::test_;
std::string CambridgeTest::root_;

void ExpectSamePoses(const PosedImageSet& expected, const PosedImageSet& actual) {
  ASSERT_EQ(actual.images.size(), expected.images.size());
  for (size_t i = 0; i < actual.images.size(); ++i) {
    const PosedImage& a = actual.images[i];
    const PosedImage& e = expected.images[i];
    EXPECT_TRUE(a.has_pose);
    EXPECT_LT(a.cam_from_world.rotation.angularDistance(e.cam_from_world.rotation), 1e-9);
    EXPECT_LT((a.cam_from_world.translation - e.cam_from_world.translation).norm(), 1e-9);
    const Camera& ca = actual.cameras[a.camera_id];
    const Camera& ce = expected.cameras[e.camera_id];
    EXPECT_EQ(ca.width, ce.width);
    EXPECT_EQ(ca.height, ce.height);
    EXPECT_DOUBLE_EQ(ca.FocalX(), ce.FocalX());
    EXPECT_DOUBLE_EQ(ca.PrincipalX(), ce.PrincipalX());
    EXPECT_DOUBLE_EQ(ca.PrincipalY(), ce.PrincipalY());
  }
}

TEST_F(CambridgeTest, ReadsTheSamePosesAndCamerasAsTheOriginal) {
  PosedImageSet train, test;
  std::string error;
  int skipped = -1;
  ASSERT_TRUE(ReadDataset(root_, Split::kTrain, &train, &error, &skipped)) << error;
  EXPECT_EQ(skipped, 0);
  ASSERT_TRUE(ReadDataset(root_, Split::kTest, &test, &error)) << error;
  ExpectSamePoses(train_, train);
  ExpectSamePoses(test_, test);
  EXPECT_EQ(test.images[0].name, "seq2/frame00001.png");
  // One focal length in the model: one camera, not one per image.
  EXPECT_EQ(train.cameras.size(), 1u);
}

TEST_F(CambridgeTest, QueriesReadThisWayLocalise) {
  PosedImageSet test;
  std::string error;
  ASSERT_TRUE(ReadCambridge(root_, Split::kTest, &test, nullptr, &error)) << error;
  EXPECT_GE(testing::QueryRecalls(testing::SmallSceneMap().map, test)[0], 0.9);
}

TEST_F(CambridgeTest, ImagesTheModelLacksAreLeftOutAndCounted) {
  const std::string root = testing::MakeTempDir("air_hloc_cambridge_gap_");
  std::filesystem::copy(
      root_, root,
      std::filesystem::copy_options::recursive | std::filesystem::copy_options::overwrite_existing);
  std::string nvm;
  int count = 0;
  for (size_t i = 1; i < train_.images.size(); ++i, ++count) {
    nvm +=
        NvmLine(FrameStem(1, static_cast<int>(i)) + ".jpg", 525, train_.images[i].cam_from_world);
  }
  WriteText(root + "/reconstruction.nvm", "NVM_V3\n" + std::to_string(count) + "\n" + nvm);
  PosedImageSet train, test;
  std::string error;
  int skipped = 0;
  ASSERT_TRUE(ReadCambridge(root, Split::kTrain, &train, &skipped, &error)) << error;
  EXPECT_EQ(skipped, 1);
  EXPECT_EQ(train.images.size(), train_.images.size() - 1);
  EXPECT_EQ(train.images[0].name, FrameStem(1, 1) + ".png");
  // Not one test image is in this model.
  EXPECT_FALSE(ReadCambridge(root, Split::kTest, &test, &skipped, &error));
  EXPECT_NE(error.find("none of its images"), std::string::npos) << error;
}

TEST_F(CambridgeTest, IntrinsicsFileOverridesTheModel) {
  const std::string root = testing::MakeTempDir("air_hloc_cambridge_k_");
  std::filesystem::copy(
      root_, root,
      std::filesystem::copy_options::recursive | std::filesystem::copy_options::overwrite_existing);
  WriteText(root + "/intrinsics.txt", "640 480 500 510 320 240\n");
  PosedImageSet test;
  std::string error;
  ASSERT_TRUE(ReadCambridge(root, Split::kTest, &test, nullptr, &error)) << error;
  ASSERT_EQ(test.cameras.size(), 1u);
  EXPECT_DOUBLE_EQ(test.cameras[0].FocalY(), 510);
  EXPECT_DOUBLE_EQ(test.cameras[0].PrincipalX(), 320);
}

TEST(NvmTest, CameraCentreAndRotationFollowVisualSfm) {
  // A camera at C = (1, 2, 3) turned 90 degrees about y: the world point C + 2 * (its
  // optical axis in the world) must land 2 m in front of it.
  const Eigen::Quaterniond cam_from_world_rotation(
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()));
  const Eigen::Quaterniond& q = cam_from_world_rotation;
  char text[256];
  std::snprintf(text, sizeof(text),
                "NVM_V3\n\n1\nseq1/frame00001.jpg 1600 %.17g %.17g %.17g %.17g 1 2 3 -0.1 0\n\n0\n",
                q.w(), q.x(), q.y(), q.z());
  std::vector<NvmCamera> cameras;
  std::string error;
  ASSERT_TRUE(ParseNvmCameras(text, &cameras, nullptr, &error)) << error;
  ASSERT_EQ(cameras.size(), 1u);
  const Rigid3d& cam_from_world = cameras[0].cam_from_world;
  EXPECT_LT((cam_from_world * Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
  const Eigen::Vector3d axis_in_world = q.inverse() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d ahead = cam_from_world * (Eigen::Vector3d(1, 2, 3) + 2 * axis_in_world);
  EXPECT_LT((ahead - Eigen::Vector3d(0, 0, 2)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(cameras[0].focal, 1600);
  EXPECT_DOUBLE_EQ(cameras[0].radial, -0.1);
}

TEST(NvmTest, FixedKHeaderIsRead) {
  std::vector<NvmCamera> cameras;
  std::vector<double> k;
  std::string error;
  ASSERT_TRUE(ParseNvmCameras("NVM_V3 FixedK 500 320 510 240 0\n1\na.jpg 500 1 0 0 0 0 0 0 0 0\n",
                              &cameras, &k, &error))
      << error;
  EXPECT_EQ(k, std::vector<double>({500, 320, 510, 240}));
}

TEST(NvmTest, BadModelsFailWithTheirLine) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "empty model"},
      {"NVM_V3_R9T\n1\n", "NVM_V3_R9T"},
      {"NVM_V3\nmany\n", "number of cameras"},
      {"NVM_V3\n-1\n", "number of cameras"},
      {"NVM_V3\n2000000000\na.jpg 1 1 0 0 0 0 0 0 0 0\n", "lines left"},
      {"NVM_V3\n2\na.jpg 1 1 0 0 0 0 0 0 0 0\n\n", "ends after 1 of 2"},
      {"NVM_V3\n1\na.jpg 1 1 0 0 0 0 0 0 0\n", "line 3: expected"},
      {"NVM_V3\n1\na.jpg 1 1 0 0 0 nan 0 0 0 0\n", "line 3: expected"},
      {"NVM_V3\n1\na.jpg 0 1 0 0 0 0 0 0 0 0\n", "focal length must be > 0"},
      {"NVM_V3\n1\na.jpg 1 2 0 0 0 0 0 0 0 0\n", "not unit"},
      {"NVM_V3 FixedK 1 2\n0\n", "FixedK"},
  };
  for (const auto& [text, message] : cases) {
    std::vector<NvmCamera> cameras;
    std::string error;
    EXPECT_FALSE(ParseNvmCameras(text, &cameras, nullptr, &error)) << text;
    EXPECT_NE(error.find(message), std::string::npos) << text << " -> " << error;
  }
}

TEST_F(CambridgeTest, BadLayoutsNameTheProblem) {
  const std::string root = testing::MakeTempDir("air_hloc_cambridge_bad_");
  PosedImageSet set;
  std::string error;
  WriteText(root + "/dataset_train.txt", "h\nh\nh\nseq1/frame00001.png 1 2 3\n");
  EXPECT_FALSE(ReadDataset(root, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("dataset_train.txt:4: expected"), std::string::npos) << error;
  WriteText(root + "/dataset_train.txt", "h\nh\nh\n");
  EXPECT_FALSE(ReadDataset(root, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("lists no images"), std::string::npos) << error;
  EXPECT_FALSE(ReadDataset(root, Split::kTest, &set, &error));
  EXPECT_NE(error.find("missing split file"), std::string::npos) << error;
  WriteText(root + "/dataset_train.txt", "h\nh\nh\nseq1/frame00001.png 1 2 3 1 0 0 0\n");
  EXPECT_FALSE(ReadDataset(root, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("reconstruction.nvm"), std::string::npos) << error;
  WriteText(root + "/reconstruction.nvm", "NVM_V3\n0\n");
  EXPECT_FALSE(ReadDataset(root, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("no cameras"), std::string::npos) << error;
  WriteText(root + "/reconstruction.nvm", "NVM_V3\n1\nseq1/frame00001.jpg 5 1 0 0 0 0 0 0 0 0\n");
  EXPECT_FALSE(ReadDataset(root, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("cannot read image"), std::string::npos) << error;
}

}  // namespace
}  // namespace air_hloc
