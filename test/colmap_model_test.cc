// COLMAP model files: binary and text round trips, the documented byte layout, the camera
// model table and clear failures on bad files.
#include "air_hloc/io/colmap_model.h"

#include <gtest/gtest.h>

#include <cstring>

#include "air_hloc/io/colmap_map.h"
#include "air_hloc/util/file_util.h"
#include "support/temp_dir.h"

namespace air_hloc {
namespace {

ColmapModel SmallModel() {
  ColmapModel m;
  Camera radial;
  radial.model = CameraModel::kSimpleRadial;
  radial.width = 640;
  radial.height = 480;
  radial.params = {500.25, 320.5, 240.5, -0.0123456789012345};
  Camera opencv;
  opencv.model = CameraModel::kOpenCV;
  opencv.width = 320;
  opencv.height = 200;
  opencv.params = {300, 301.5, 160, 100, 0.01, -0.002, 0.0003, -0.0004};
  m.cameras = {{7, radial}, {3, opencv}};
  ColmapImage a;
  a.image_id = 11;
  a.camera_id = 7;
  a.name = "seq-01/frame-000000.color.jpg";
  a.cam_from_world = Rigid3d(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3).normalized(),
                             Eigen::Vector3d(1.0 / 3.0, -2.5, 1e-9));
  a.points2d = {{10.5, 20.25}, {100.125, 7.0}, {33.0, 44.0}};
  a.point3d_ids = {5, kColmapNoPoint3D, 9};
  ColmapImage b;
  b.image_id = 2;
  b.camera_id = 3;
  b.name = "b.png";
  b.points2d = {{1.5, 2.5}, {3.5, 4.5}};
  b.point3d_ids = {9, 5};
  ColmapImage c;  // no points2D: its text line is empty
  c.image_id = 40;
  c.camera_id = 3;
  c.name = "c.png";
  m.images = {a, b, c};
  ColmapPoint3D p5;
  p5.point3d_id = 5;
  p5.xyz = {0.1, -0.2, 3.3};
  p5.rgb[0] = 255;
  p5.rgb[1] = 0;
  p5.rgb[2] = 17;
  p5.error = 0.75;
  p5.track = {{11, 0}, {2, 1}};
  ColmapPoint3D p9;
  p9.point3d_id = 9;
  p9.xyz = {1e3, 2.0, -5.5};
  p9.error = 1.25;
  p9.track = {{11, 2}, {2, 0}};
  m.points3d = {p5, p9};
  return m;
}

void ExpectSameModel(const ColmapModel& a, const ColmapModel& b) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t i = 0; i < a.cameras.size(); ++i) {
    EXPECT_EQ(a.cameras[i].camera_id, b.cameras[i].camera_id);
    EXPECT_EQ(a.cameras[i].camera.model, b.cameras[i].camera.model);
    EXPECT_EQ(a.cameras[i].camera.width, b.cameras[i].camera.width);
    EXPECT_EQ(a.cameras[i].camera.height, b.cameras[i].camera.height);
    EXPECT_EQ(a.cameras[i].camera.params, b.cameras[i].camera.params);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    const ColmapImage &x = a.images[i], &y = b.images[i];
    EXPECT_EQ(x.image_id, y.image_id);
    EXPECT_EQ(x.camera_id, y.camera_id);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.cam_from_world.rotation.coeffs(), y.cam_from_world.rotation.coeffs());
    EXPECT_EQ(x.cam_from_world.translation, y.cam_from_world.translation);
    EXPECT_EQ(x.points2d, y.points2d);
    EXPECT_EQ(x.point3d_ids, y.point3d_ids);
  }
  ASSERT_EQ(a.points3d.size(), b.points3d.size());
  for (size_t i = 0; i < a.points3d.size(); ++i) {
    const ColmapPoint3D &x = a.points3d[i], &y = b.points3d[i];
    EXPECT_EQ(x.point3d_id, y.point3d_id);
    EXPECT_EQ(x.xyz, y.xyz);
    EXPECT_EQ(0, std::memcmp(x.rgb, y.rgb, 3));
    EXPECT_EQ(x.error, y.error);
    ASSERT_EQ(x.track.size(), y.track.size());
    for (size_t t = 0; t < x.track.size(); ++t) {
      EXPECT_EQ(x.track[t].image_id, y.track[t].image_id);
      EXPECT_EQ(x.track[t].point2d_idx, y.track[t].point2d_idx);
    }
  }
}

TEST(ColmapModelTest, BinaryAndTextRoundTripExactly) {
  const ColmapModel model = SmallModel();
  std::string error;
  ASSERT_TRUE(model.Validate(&error)) << error;
  for (ColmapFormat format : {ColmapFormat::kBinary, ColmapFormat::kText}) {
    testing::TempDir dir;
    const std::string out = JoinPath(dir.path(), "sparse/0");
    ASSERT_TRUE(WriteColmapModel(out, format, model, &error)) << error;
    const char* ext = format == ColmapFormat::kBinary ? ".bin" : ".txt";
    EXPECT_TRUE(FileExists(JoinPath(out, std::string("points3D") + ext)));
    ColmapModel back;
    ASSERT_TRUE(ReadColmapModel(out, &back, &error)) << error;
    ExpectSameModel(model, back);
  }
}

// cameras.bin as COLMAP's documentation lays it out, written byte by byte here rather than
// by the writer under test: uint64 count, then uint32 id, int32 model id, uint64 width,
// uint64 height, double params.
TEST(ColmapModelTest, ReadsTheDocumentedBinaryLayout) {
  testing::TempDir dir;
  std::string cameras;
  auto put = [&cameras](const auto& v) {
    cameras.append(reinterpret_cast<const char*>(&v), sizeof(v));
  };
  put(uint64_t{1});
  put(uint32_t{42});
  put(int32_t{1});  // PINHOLE
  put(uint64_t{800});
  put(uint64_t{600});
  for (double p : {700.0, 710.0, 400.5, 300.5}) put(p);
  std::string error;
  ASSERT_TRUE(WriteFileAtomically(JoinPath(dir.path(), "cameras.bin"), cameras, &error));
  std::string images;
  auto put_image = [&images](const auto& v) {
    images.append(reinterpret_cast<const char*>(&v), sizeof(v));
  };
  put_image(uint64_t{1});
  put_image(uint32_t{5});
  for (double v : {1.0, 0.0, 0.0, 0.0, 0.5, 0.25, 2.0}) put_image(v);
  put_image(uint32_t{42});
  images += std::string("im.jpg") + '\0';
  put_image(uint64_t{1});
  put_image(12.5);
  put_image(13.5);
  put_image(int64_t{-1});
  ASSERT_TRUE(WriteFileAtomically(JoinPath(dir.path(), "images.bin"), images, &error));
  std::string points(8, '\0');  // zero points
  ASSERT_TRUE(WriteFileAtomically(JoinPath(dir.path(), "points3D.bin"), points, &error));

  ColmapModel model;
  ASSERT_TRUE(ReadColmapModel(dir.path(), &model, &error)) << error;
  ASSERT_EQ(model.cameras.size(), 1u);
  EXPECT_EQ(model.cameras[0].camera_id, 42u);
  EXPECT_EQ(model.cameras[0].camera.model, CameraModel::kPinhole);
  EXPECT_EQ(model.cameras[0].camera.width, 800);
  EXPECT_EQ(model.cameras[0].camera.params, (std::vector<double>{700, 710, 400.5, 300.5}));
  ASSERT_EQ(model.images.size(), 1u);
  EXPECT_EQ(model.images[0].name, "im.jpg");
  EXPECT_EQ(model.images[0].cam_from_world.translation, Eigen::Vector3d(0.5, 0.25, 2.0));
  EXPECT_EQ(model.images[0].points2d[0], Eigen::Vector2d(12.5, 13.5));
  EXPECT_EQ(model.images[0].point3d_ids[0], kColmapNoPoint3D);

  // COLMAP's pixel convention: the principal point moves by half a pixel.
  const Camera ours = CameraFromColmap(model.cameras[0].camera);
  EXPECT_DOUBLE_EQ(ours.PrincipalX(), 400.0);
  EXPECT_DOUBLE_EQ(ours.PrincipalY(), 300.0);
  EXPECT_EQ(CameraToColmap(ours).params, model.cameras[0].camera.params);

  // Truncated: every prefix of images.bin fails cleanly.
  for (size_t cut : {size_t{0}, size_t{7}, size_t{30}, images.size() - 1}) {
    ASSERT_TRUE(
        WriteFileAtomically(JoinPath(dir.path(), "images.bin"), images.substr(0, cut), &error));
    EXPECT_FALSE(ReadColmapModel(dir.path(), &model, &error));
    EXPECT_NE(error.find("images.bin: truncated"), std::string::npos) << error;
  }
}

TEST(ColmapModelTest, CameraModelTable) {
  for (CameraModel m : {CameraModel::kSimplePinhole, CameraModel::kPinhole,
                        CameraModel::kSimpleRadial, CameraModel::kRadial, CameraModel::kOpenCV}) {
    const int id = ColmapModelId(m);
    ASSERT_GE(id, 0);
    CameraModel back;
    std::string name;
    ASSERT_TRUE(CameraModelFromColmapId(id, &back, &name));
    EXPECT_EQ(back, m);
    EXPECT_EQ(name, CameraModelName(m));
  }
  EXPECT_EQ(ColmapModelId(CameraModel::kOpenCV), 4);
  CameraModel model;
  std::string name;
  EXPECT_FALSE(CameraModelFromColmapId(7, &model, &name));
  EXPECT_EQ(name, "FOV");
  EXPECT_FALSE(CameraModelFromColmapId(99, &model, &name));
}

TEST(ColmapModelTest, UnsupportedCameraModelIsNamed) {
  testing::TempDir dir;
  std::string error;
  ColmapModel model = SmallModel();
  ASSERT_TRUE(WriteColmapModel(dir.path(), ColmapFormat::kBinary, model, &error)) << error;
  std::string bytes;
  ASSERT_TRUE(ReadFileToString(JoinPath(dir.path(), "cameras.bin"), &bytes, &error));
  const int32_t fov = 7;
  std::memcpy(&bytes[8 + 4], &fov, 4);  // first camera's model id
  ASSERT_TRUE(WriteFileAtomically(JoinPath(dir.path(), "cameras.bin"), bytes, &error));
  EXPECT_FALSE(ReadColmapModel(dir.path(), &model, &error));
  EXPECT_NE(error.find("FOV"), std::string::npos) << error;
}

TEST(ColmapModelTest, TextErrorsNameFileAndLine) {
  testing::TempDir dir;
  std::string error;
  ASSERT_TRUE(WriteColmapModel(dir.path(), ColmapFormat::kText, SmallModel(), &error));
  testing::WriteText(JoinPath(dir.path(), "cameras.txt"),
                     "# comment\n7 SIMPLE_RADIAL 640 480 500 320 240\n");
  ColmapModel model;
  EXPECT_FALSE(ReadColmapModel(dir.path(), &model, &error));
  EXPECT_NE(error.find("cameras.txt:2"), std::string::npos) << error;
  EXPECT_NE(error.find("takes 4 parameters"), std::string::npos) << error;
  testing::WriteText(JoinPath(dir.path(), "cameras.txt"), "7 FOV 640 480 500 500 320 240 0.1\n");
  EXPECT_FALSE(ReadColmapModel(dir.path(), &model, &error));
  EXPECT_NE(error.find("FOV"), std::string::npos) << error;
}

TEST(ColmapModelTest, InconsistentModelsAreRejected) {
  std::string error;
  ColmapModel m = SmallModel();
  m.images[1].camera_id = 99;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("camera 99"), std::string::npos) << error;
  m = SmallModel();
  m.points3d[0].track[1].point2d_idx = 2;  // image 2 has two points2D
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("only 2"), std::string::npos) << error;
  m = SmallModel();
  m.images[0].point3d_ids[1] = 1234;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("3D point 1234"), std::string::npos) << error;
  testing::TempDir dir;
  EXPECT_FALSE(WriteColmapModel(dir.path(), ColmapFormat::kBinary, m, &error));
  EXPECT_FALSE(FileExists(JoinPath(dir.path(), "cameras.bin")));
  EXPECT_FALSE(ReadColmapModel(dir.path(), &m, &error));
  EXPECT_NE(error.find("not a COLMAP model"), std::string::npos) << error;
}

}  // namespace
}  // namespace air_hloc
