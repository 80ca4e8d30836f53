// The backend factory: a map's stored backends decide the query-side extractor and global
// descriptor; anything that would make query and map features incomparable is refused.
#include "air_hloc/features/backend.h"

#include <gtest/gtest.h>

#include "air_hloc/map/map.h"
#include "air_hloc/util/file_util.h"
#include "support/temp_dir.h"

namespace air_hloc {
namespace {

Map TinyMap(int descriptor_dim) {
  Map map;
  map.cameras.push_back(Camera::Pinhole(64, 48, 50, 50, 32, 24));
  MapImage im;
  im.name = "a.png";
  im.features.keypoints = KeypointMatrix::Zero(2, 2);
  im.features.scales = Eigen::VectorXf::Ones(2);
  im.features.descriptors = DescriptorMatrix::Constant(2, descriptor_dim, 0.1f);
  im.point3d_ids = {kNoPoint3D, kNoPoint3D};
  map.images.push_back(im);
  map.vlad.centers = DescriptorMatrix::Constant(4, descriptor_dim, 0.1f);
  map.global_descriptors = DescriptorMatrix::Zero(1, map.vlad.OutputDim());
  return map;
}

TEST(BackendTest, FileSha256MatchesTheKnownDigest) {
  testing::TempDir dir;
  const std::string path = JoinPath(dir.path(), "abc.onnx");
  testing::WriteText(path, "abc");
  std::string hex, error;
  ASSERT_TRUE(FileSha256(path, &hex, &error)) << error;
  EXPECT_EQ(hex, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_FALSE(FileSha256(JoinPath(dir.path(), "missing.onnx"), &hex, &error));
  EXPECT_NE(error.find("missing.onnx"), std::string::npos) << error;
}

TEST(BackendTest, DefaultsAreSiftAndVlad) {
  const Map map = TinyMap(128);
  std::unique_ptr<LocalFeatureExtractor> extractor;
  std::unique_ptr<GlobalDescriptor> global;
  std::string error;
  ASSERT_TRUE(MakeLocalExtractor(map, BackendOptions(), &extractor, &error)) << error;
  EXPECT_EQ(extractor->Name(), "rootsift");
  ASSERT_TRUE(MakeGlobalDescriptor(map, BackendOptions(), &global, &error)) << error;
  EXPECT_EQ(global->Name(), "vlad");
}

TEST(BackendTest, IncomparableBackendsAreRefused) {
  std::unique_ptr<LocalFeatureExtractor> extractor;
  std::unique_ptr<GlobalDescriptor> global;
  std::string error;
  // 256-dimensional map descriptors (SuperPoint's) cannot be matched with SIFT's 128.
  Map map = TinyMap(256);
  EXPECT_FALSE(MakeLocalExtractor(map, BackendOptions(), &extractor, &error));
  EXPECT_NE(error.find("256-dimensional"), std::string::npos) << error;

  map = TinyMap(128);
  map.backends.local = {"external", "superpoint", "", ""};
  EXPECT_FALSE(MakeLocalExtractor(map, BackendOptions(), &extractor, &error));
  EXPECT_NE(error.find("superpoint"), std::string::npos) << error;

  map.backends.global.kind = "external";
  map.global_model = "eigenplaces";
  EXPECT_FALSE(MakeGlobalDescriptor(map, BackendOptions(), &global, &error));
  EXPECT_NE(error.find("eigenplaces"), std::string::npos) << error;

  map.backends.global.kind = "made-up";
  EXPECT_FALSE(MakeGlobalDescriptor(map, BackendOptions(), &global, &error));
  EXPECT_NE(error.find("made-up"), std::string::npos) << error;

  // A model file for a backend that takes none would silently go unused.
  map = TinyMap(128);
  BackendOptions with_model;
  with_model.global_model = "netvlad.onnx";
  EXPECT_FALSE(MakeGlobalDescriptor(map, with_model, &global, &error));
  EXPECT_NE(error.find("netvlad.onnx"), std::string::npos) << error;
  map.vlad.centers.resize(0, 0);
  EXPECT_FALSE(MakeGlobalDescriptor(map, BackendOptions(), &global, &error));
  EXPECT_NE(error.find("no VLAD codebook"), std::string::npos) << error;
}

}  // namespace
}  // namespace air_hloc
