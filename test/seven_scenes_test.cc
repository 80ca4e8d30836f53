#include "air_hloc/dataset/seven_scenes.h"

#include <dirent.h>
#include <dlfcn.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "support/temp_dir.h"

// Test hook: readdir fails with EIO after this many more successful calls (-1: never), as
// a failing disk does mid-listing. Interposes libc's readdir for the whole test binary.
std::atomic<int> g_readdir_calls_before_failure{-1};

extern "C" struct dirent* readdir(DIR* dir) {
  using Readdir = struct dirent* (*)(DIR*);
  static const Readdir real = reinterpret_cast<Readdir>(dlsym(RTLD_NEXT, "readdir"));
  int left = g_readdir_calls_before_failure.load();
  while (left > 0 && !g_readdir_calls_before_failure.compare_exchange_weak(left, left - 1)) {
  }
  if (left == 0) {
    errno = EIO;
    return nullptr;
  }
  return real(dir);
}

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

using testing::TempDir;

void WriteText(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// world_from_camera: rotation of `angle` about axis, then centre.
Eigen::Matrix4d MakePose(double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& centre) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  m.block<3, 1>(0, 3) = centre;
  return m;
}

std::string PoseText(const Eigen::Matrix4d& m) {
  std::ostringstream out;
  out.precision(12);
  for (int r = 0; r < 4; ++r) {
    out << m(r, 0) << "\t" << m(r, 1) << "  " << m(r, 2) << " " << m(r, 3) << " \n";
  }
  return out.str();
}

class SevenScenesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(dir_.path().empty());
    root_ = dir_.path();
    WriteText(root_ + "/intrinsics.txt",
              "# width height fx fy cx cy\n\n320 240 300.5 301 159.5 119.5\n");
    WriteText(root_ + "/TrainSplit.txt", "sequence1\nsequence02\n\n");
    WriteText(root_ + "/TestSplit.txt", "sequence3\n");
    WriteText(root_ + "/queries.txt",
              "# frame condition distance\nseq-03/frame-000000 night 0.25\n"
              "seq-03/frame-000001 day 1.5\n");
    poses_[0] = MakePose(0.3, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 2, 1.5));
    poses_[1] = MakePose(-1.2, Eigen::Vector3d(1, 1, 0), Eigen::Vector3d(-1, 0.5, 1.4));
    poses_[2] = MakePose(2.5, Eigen::Vector3d(0, 1, 1), Eigen::Vector3d(3, -2, 1.6));
    // Written out of order: the reader must sort by name.
    AddFrame("seq-01", 1, &poses_[1], true);
    AddFrame("seq-01", 0, &poses_[0], false);
    AddFrame("seq-02", 0, &poses_[2], true);
    AddFrame("seq-03", 0, &poses_[0], false);
    AddFrame("seq-03", 1, nullptr, false);  // query without ground truth
  }

  void AddFrame(const std::string& seq, int index, const Eigen::Matrix4d* pose, bool depth) {
    char stem[64];
    std::snprintf(stem, sizeof(stem), "%s/frame-%06d", seq.c_str(), index);
    const std::string base = root_ + "/" + stem;
    WriteText(base + ".color.jpg", "not decoded by the reader");
    if (pose != nullptr) WriteText(base + ".pose.txt", PoseText(*pose));
    if (depth) WriteText(base + ".depth.png", "depth");
  }

  TempDir dir_;
  std::string root_;
  Eigen::Matrix4d poses_[3];
};

TEST_F(SevenScenesTest, ReadsTrainSplit) {
  PosedImageSet set;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(root_, Split::kTrain, &set, &error)) << error;
  ASSERT_EQ(set.cameras.size(), 1u);
  const Camera& camera = set.cameras[0];
  EXPECT_EQ(camera.model, CameraModel::kPinhole);
  EXPECT_EQ(camera.width, 320);
  EXPECT_EQ(camera.height, 240);
  ASSERT_EQ(camera.params.size(), 4u);
  EXPECT_DOUBLE_EQ(camera.params[0], 300.5);
  EXPECT_DOUBLE_EQ(camera.params[1], 301);
  EXPECT_DOUBLE_EQ(camera.params[2], 159.5);
  EXPECT_DOUBLE_EQ(camera.params[3], 119.5);

  ASSERT_EQ(set.images.size(), 3u);
  EXPECT_EQ(set.images[0].name, "seq-01/frame-000000.color.jpg");
  EXPECT_EQ(set.images[1].name, "seq-01/frame-000001.color.jpg");
  EXPECT_EQ(set.images[2].name, "seq-02/frame-000000.color.jpg");
  EXPECT_EQ(set.images[0].image_path, root_ + "/seq-01/frame-000000.color.jpg");
  EXPECT_TRUE(set.images[0].depth_path.empty());
  EXPECT_EQ(set.images[1].depth_path, root_ + "/seq-01/frame-000001.depth.png");

  // cam_from_world is the inverse of the file's world_from_camera.
  const int pose_of_image[3] = {0, 1, 2};
  for (int i = 0; i < 3; ++i) {
    const PosedImage& image = set.images[i];
    ASSERT_TRUE(image.has_pose);
    const Eigen::Matrix4d& world_from_cam = poses_[pose_of_image[i]];
    const Eigen::Vector3d p_cam(0.3, -0.2, 2.0);
    const Eigen::Vector3d p_world = (world_from_cam * p_cam.homogeneous()).head<3>();
    EXPECT_LT((image.cam_from_world * p_world - p_cam).norm(), 1e-9) << image.name;
    EXPECT_EQ(image.camera_id, 0);
  }
}

TEST_F(SevenScenesTest, ReadsTestSplitWithConditions) {
  PosedImageSet set;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(root_, Split::kTest, &set, &error)) << error;
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_TRUE(set.images[0].has_pose);
  EXPECT_FALSE(set.images[1].has_pose);
  EXPECT_EQ(set.images[0].condition, "night");
  EXPECT_DOUBLE_EQ(set.images[0].distance_to_map_m, 0.25);
  EXPECT_EQ(set.images[1].condition, "day");
  EXPECT_DOUBLE_EQ(set.images[1].distance_to_map_m, 1.5);
}

TEST_F(SevenScenesTest, DefaultsToSevenScenesIntrinsics) {
  fs::remove(root_ + "/intrinsics.txt");
  PosedImageSet set;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(root_, Split::kTrain, &set, &error)) << error;
  const Camera expected = SevenScenesDefaultCamera();
  EXPECT_EQ(set.cameras[0].width, 640);
  EXPECT_EQ(set.cameras[0].height, 480);
  EXPECT_EQ(set.cameras[0].params, expected.params);
  EXPECT_DOUBLE_EQ(expected.params[0], 585.0);
}

TEST_F(SevenScenesTest, MalformedIntrinsicsNameFileAndLine) {
  WriteText(root_ + "/intrinsics.txt", "# comment\n320 240 300 301 159.5\n");
  PosedImageSet set;
  std::string error;
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("intrinsics.txt:2"), std::string::npos) << error;

  WriteText(root_ + "/intrinsics.txt", "320 240 -300 301 159.5 119.5\n");
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("intrinsics.txt:1"), std::string::npos) << error;

  WriteText(root_ + "/intrinsics.txt", "320 240 300 301 159.5 abc\n");
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("abc"), std::string::npos) << error;
}

TEST_F(SevenScenesTest, PoseWithThreeRowsFails) {
  const std::string path = root_ + "/seq-02/frame-000000.pose.txt";
  WriteText(path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  Rigid3d pose;
  std::string error;
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  EXPECT_NE(error.find(path), std::string::npos) << error;
  EXPECT_NE(error.find("3 rows"), std::string::npos) << error;

  PosedImageSet set;
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find(path), std::string::npos) << error;
}

TEST_F(SevenScenesTest, PoseWithNanOrShortRowFails) {
  const std::string path = root_ + "/pose.txt";
  Rigid3d pose;
  std::string error;
  WriteText(path, "1 0 0 0\n0 1 nan 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  EXPECT_NE(error.find(path + ":2"), std::string::npos) << error;

  WriteText(path, "1 0 0 0\n0 1 0 0\n0 0 1\n0 0 0 1\n");
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  EXPECT_NE(error.find(path + ":3"), std::string::npos) << error;

  WriteText(path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n0 0 0 1\n");
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  EXPECT_NE(error.find(path + ":5"), std::string::npos) << error;

  EXPECT_FALSE(ReadPoseFile(root_ + "/missing.pose.txt", &pose, &error));
  EXPECT_NE(error.find("missing.pose.txt"), std::string::npos) << error;
}

TEST_F(SevenScenesTest, NonRigidPoseFails) {
  const std::string path = root_ + "/pose.txt";
  Rigid3d pose;
  std::string error;
  WriteText(path, "2 0 0 0\n0 2 0 0\n0 0 2 0\n0 0 0 1\n");  // scaled
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  EXPECT_NE(error.find("rigid"), std::string::npos) << error;
  WriteText(path, "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");  // reflection
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));
  WriteText(path, "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0.5 0 1\n");  // projective last row
  EXPECT_FALSE(ReadPoseFile(path, &pose, &error));

  // Slightly non-orthonormal (as in real 7-Scenes files) is accepted and cleaned up.
  WriteText(path, "1.0002 0 0 1\n0 0.9999 0 2\n0 0 1 3\n0 0 0 1\n");
  ASSERT_TRUE(ReadPoseFile(path, &pose, &error)) << error;
  EXPECT_NEAR(pose.rotation.norm(), 1.0, 1e-12);
  EXPECT_LT((pose.translation - Eigen::Vector3d(1, 2, 3)).norm(), 1e-12);
}

TEST_F(SevenScenesTest, MissingOrMalformedSplitNamesFile) {
  fs::remove(root_ + "/TrainSplit.txt");
  PosedImageSet set;
  std::string error;
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("TrainSplit.txt"), std::string::npos) << error;

  WriteText(root_ + "/TrainSplit.txt", "sequence1\nkitchen\n");
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("TrainSplit.txt:2"), std::string::npos) << error;

  WriteText(root_ + "/TrainSplit.txt", "sequence9\n");
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("seq-09"), std::string::npos) << error;

  EXPECT_FALSE(ReadSevenScenes(root_ + "/nope", Split::kTrain, &set, &error));
  EXPECT_NE(error.find("nope"), std::string::npos) << error;
}

TEST_F(SevenScenesTest, MissingMappingPoseAndBadQueriesFileFail) {
  fs::remove(root_ + "/seq-01/frame-000001.pose.txt");
  PosedImageSet set;
  std::string error;
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTrain, &set, &error));
  EXPECT_NE(error.find("frame-000001.pose.txt"), std::string::npos) << error;

  WriteText(root_ + "/queries.txt", "seq-03/frame-000000 night 0.25\nseq-03/frame-000001\n");
  EXPECT_FALSE(ReadSevenScenes(root_, Split::kTest, &set, &error));
  EXPECT_NE(error.find("queries.txt:2"), std::string::npos) << error;
}

TEST_F(SevenScenesTest, ReadErrorMidListingIsAnError) {
  // Opening the listing reads up to 3 entries (".", ".." and the first file) of the 7 in
  // seq-01: the failure hits a later step.
  for (int calls : {3, 5}) {
    SCOPED_TRACE(calls);
    PosedImageSet set;
    std::string error;
    g_readdir_calls_before_failure = calls;
    bool ok = true;
    EXPECT_NO_THROW(ok = ReadSevenScenes(root_, Split::kTrain, &set, &error));
    g_readdir_calls_before_failure = -1;
    EXPECT_FALSE(ok);
    EXPECT_NE(error.find("cannot list " + root_ + "/seq-01"), std::string::npos) << error;
    EXPECT_TRUE(set.images.empty());
  }
  PosedImageSet set;
  std::string error;
  EXPECT_TRUE(ReadSevenScenes(root_, Split::kTrain, &set, &error)) << error;
}

TEST(ParseSequenceNameTest, AcceptsKnownForms) {
  int sequence = 0;
  EXPECT_TRUE(ParseSequenceName("sequence5", &sequence));
  EXPECT_EQ(sequence, 5);
  EXPECT_TRUE(ParseSequenceName("sequence05", &sequence));
  EXPECT_EQ(sequence, 5);
  EXPECT_TRUE(ParseSequenceName("seq-12", &sequence));
  EXPECT_EQ(sequence, 12);
  EXPECT_TRUE(ParseSequenceName("7", &sequence));
  EXPECT_EQ(sequence, 7);
  EXPECT_FALSE(ParseSequenceName("sequence", &sequence));
  EXPECT_FALSE(ParseSequenceName("seq-1a", &sequence));
  EXPECT_FALSE(ParseSequenceName("kitchen", &sequence));
  EXPECT_FALSE(ParseSequenceName("-3", &sequence));
  EXPECT_FALSE(ParseSequenceName("", &sequence));
}

}  // namespace
}  // namespace air_hloc
