// COLMAP/hloc import and export on the generated scene: the map exported as a COLMAP model
// (.bin and .txt) with hloc feature files, imported again with and without them, gives the
// same poses and points and localises the scene's queries as well as the built map.
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgcodecs.hpp>

#include "air_hloc/eval/metrics.h"
#include "air_hloc/io/colmap_map.h"
#include "air_hloc/io/hloc_features.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "support/scene_recall.h"
#include "support/temp_dir.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

const Map& BuiltMap() { return testing::SmallSceneMap().map; }

// Recall at the tightest threshold over the small scene's queries.
double Recall(const Map& map) { return testing::SmallSceneRecalls(map).front(); }
double BuiltRecall() {
  static const double recall = Recall(testing::SmallSceneMap().map);
  return recall;
}

// The built map's features as hloc files.
void WriteH5(const Map& map, const std::string& features, const std::string& global) {
  std::string error;
  HlocFeatureWriter local, glob;
  ASSERT_TRUE(local.Create(features, /*half=*/true, &error)) << error;
  ASSERT_TRUE(glob.Create(global, false, &error)) << error;
  for (int i = 0; i < map.NumImages(); ++i) {
    HlocLocalFeatures f;
    f.keypoints = map.images[i].features.keypoints;
    f.descriptors = map.images[i].features.descriptors;
    f.width = map.cameras[0].width;
    f.height = map.cameras[0].height;
    ASSERT_TRUE(local.WriteLocal(map.images[i].name, f, &error)) << error;
    ASSERT_TRUE(
        glob.WriteGlobal(map.images[i].name, map.global_descriptors.row(i).transpose(), &error))
        << error;
  }
  ASSERT_TRUE(local.Commit(&error)) << error;
  ASSERT_TRUE(glob.Commit(&error)) << error;
}

void ExpectSameStructure(const Map& a, const Map& b) {
  ASSERT_EQ(a.NumImages(), b.NumImages());
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t c = 0; c < a.cameras.size(); ++c) {
    EXPECT_EQ(a.cameras[c].model, b.cameras[c].model);
    for (size_t k = 0; k < a.cameras[c].params.size(); ++k)
      EXPECT_DOUBLE_EQ(a.cameras[c].params[k], b.cameras[c].params[k]);
  }
  for (int i = 0; i < a.NumImages(); ++i) {
    EXPECT_EQ(a.images[i].name, b.images[i].name);
    EXPECT_EQ(a.images[i].camera_id, b.images[i].camera_id);
    EXPECT_LT(PositionErrorMeters(a.images[i].cam_from_world, b.images[i].cam_from_world), 1e-12);
    EXPECT_LT(RotationErrorDegrees(a.images[i].cam_from_world, b.images[i].cam_from_world), 1e-6);
  }
}

class ColmapImportTest : public ::testing::TestWithParam<ColmapFormat> {};

TEST_P(ColmapImportTest, ExportImportRoundTripWithHlocFeatures) {
  const Map& built = BuiltMap();
  ASSERT_GT(built.NumImages(), 0);
  testing::TempDir dir;
  std::string error;
  ColmapModel model;
  ASSERT_TRUE(MapToColmapModel(built, &model, &error)) << error;
  ASSERT_TRUE(WriteColmapModel(JoinPath(dir.path(), "model"), GetParam(), model, &error)) << error;
  ColmapModel read;
  ASSERT_TRUE(ReadColmapModel(JoinPath(dir.path(), "model"), &read, &error)) << error;
  const std::string feats = JoinPath(dir.path(), "feats-sift.h5");
  const std::string global = JoinPath(dir.path(), "global-feats-vlad.h5");
  WriteH5(built, feats, global);

  ColmapImportOptions options;
  options.features_path = feats;
  options.features_are_sift = true;
  Map imported;
  ASSERT_TRUE(ImportColmapModel(options, read, &imported, &error)) << error;
  ExpectSameStructure(built, imported);
  EXPECT_EQ(imported.backends.local.kind, "sift");
  // Same points, same ids (every built point has an observation, so none is dropped).
  ASSERT_EQ(imported.points3d.size(), built.points3d.size());
  for (size_t p = 0; p < built.points3d.size(); ++p) {
    EXPECT_EQ(imported.points3d[p].xyz, built.points3d[p].xyz);
    EXPECT_EQ(imported.points3d[p].track_length, built.points3d[p].track_length);
  }
  for (int i = 0; i < built.NumImages(); ++i) {
    EXPECT_EQ(imported.images[i].point3d_ids, built.images[i].point3d_ids);
    EXPECT_EQ(imported.images[i].features.keypoints, built.images[i].features.keypoints);
    // float16 in the file, float16 in the map: the same values.
    EXPECT_LT((imported.images[i].features.descriptors - built.images[i].features.descriptors)
                  .cwiseAbs()
                  .maxCoeff(),
              2e-3);
  }
  // Localisation once (the format does not change the map, as checked above).
  if (GetParam() == ColmapFormat::kBinary) EXPECT_NEAR(Recall(imported), BuiltRecall(), 0.01);

  // The global file: its descriptors and its name (hloc's global-feats-NAME.h5).
  options.global_path = global;
  ASSERT_TRUE(ImportColmapModel(options, read, &imported, &error)) << error;
  EXPECT_EQ(imported.global_model, "vlad");
  EXPECT_EQ(imported.backends.global.kind, "external");
  EXPECT_LT((imported.global_descriptors - built.global_descriptors).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(ColmapImportFromImagesTest, ImportWithoutFeaturesExtractsAndAssociates) {
  const Map& built = BuiltMap();
  testing::TempDir dir;
  std::string error;
  ColmapModel model;
  ASSERT_TRUE(MapToColmapModel(built, &model, &error)) << error;
  ASSERT_TRUE(WriteColmapModel(dir.path(), ColmapFormat::kText, model, &error)) << error;
  ASSERT_TRUE(ReadColmapModel(dir.path(), &model, &error)) << error;
  ColmapImportOptions options;
  options.image_dir = testing::SmallScene();
  options.vlad.num_clusters = 32;  // as the built map
  Map imported;
  ASSERT_TRUE(ImportColmapModel(options, model, &imported, &error)) << error;
  ExpectSameStructure(built, imported);
  // The same SIFT on the same images: nearly every point finds its keypoints again.
  EXPECT_GE(imported.points3d.size(), 0.95 * built.points3d.size());
  for (const MapPoint& p : imported.points3d) EXPECT_LE(p.error, options.association_radius);
  const double recall = Recall(imported);
  std::printf("recall (tightest threshold): built %.3f, imported without features %.3f\n",
              BuiltRecall(), recall);
  EXPECT_NEAR(recall, BuiltRecall(), 0.01);
}

INSTANTIATE_TEST_SUITE_P(Formats, ColmapImportTest,
                         ::testing::Values(ColmapFormat::kBinary, ColmapFormat::kText));

class ColmapImportErrorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string error;
    ASSERT_TRUE(MapToColmapModel(BuiltMap(), &model_, &error)) << error;
  }
  ColmapModel model_;
  testing::TempDir dir_;
};

TEST_F(ColmapImportErrorTest, MissingImage) {
  ColmapImportOptions options;
  options.image_dir = testing::SmallScene();
  model_.images[3].name = "seq-01/no-such-frame.color.jpg";
  Map map;
  std::string error;
  EXPECT_FALSE(ImportColmapModel(options, model_, &map, &error));
  EXPECT_NE(error.find("no-such-frame"), std::string::npos) << error;
  EXPECT_NE(error.find("is not in"), std::string::npos) << error;
}

TEST_F(ColmapImportErrorTest, FeatureFileMismatches) {
  const Map& built = BuiltMap();
  const std::string feats = JoinPath(dir_.path(), "feats.h5");
  std::string error;
  auto write = [&](int image, int drop_keypoints, int dim) {
    HlocFeatureWriter w;
    ASSERT_TRUE(w.Create(feats, false, &error)) << error;
    for (int i = 0; i < built.NumImages(); ++i) {
      HlocLocalFeatures f;
      f.keypoints = built.images[i].features.keypoints;
      f.descriptors = built.images[i].features.descriptors;
      if (i == image) {
        f.keypoints.conservativeResize(f.keypoints.rows() - drop_keypoints, 2);
        f.descriptors.conservativeResize(f.keypoints.rows(), dim);
      }
      ASSERT_TRUE(w.WriteLocal(built.images[i].name, f, &error)) << error;
    }
    ASSERT_TRUE(w.Commit(&error)) << error;
  };
  ColmapImportOptions options;
  options.features_path = feats;
  Map map;
  write(2, 1, 128);
  EXPECT_FALSE(ImportColmapModel(options, model_, &map, &error));
  EXPECT_NE(error.find("keypoints, the COLMAP model"), std::string::npos) << error;
  write(2, 0, 64);
  EXPECT_FALSE(ImportColmapModel(options, model_, &map, &error));
  EXPECT_NE(error.find("64-dimensional descriptors"), std::string::npos) << error;
  write(-1, 0, 128);  // the map's own features, but the model names an image they lack
  model_.images[4].name = "not/in/the/file.jpg";
  EXPECT_FALSE(ImportColmapModel(options, model_, &map, &error));
  EXPECT_NE(error.find("has no image not/in/the/file.jpg"), std::string::npos) << error;
  options.features_path = JoinPath(dir_.path(), "missing.h5");
  EXPECT_FALSE(ImportColmapModel(options, model_, &map, &error));
  EXPECT_NE(error.find("does not exist"), std::string::npos) << error;
}

TEST_F(ColmapImportErrorTest, LearnedGlobalDescriptorIsNamedAndRefusedByTheLocaliser) {
  const Map& built = BuiltMap();
  const std::string feats = JoinPath(dir_.path(), "feats.h5");
  const std::string global = JoinPath(dir_.path(), "global-feats-netvlad.h5");
  WriteH5(built, feats, global);
  ColmapImportOptions options;
  options.features_path = feats;
  options.global_path = global;
  Map map;
  std::string error;
  options.features_are_sift = true;
  ASSERT_TRUE(ImportColmapModel(options, model_, &map, &error)) << error;
  EXPECT_EQ(map.global_model, "netvlad");
  EXPECT_EQ(GlobalNameFromPath("/a/global-feats-eigenplaces.h5"), "eigenplaces");
  EXPECT_EQ(GlobalNameFromPath("/a/feats.h5"), "");
  // No NetVLAD backend runs here: the query side must refuse rather than compare VLAD
  // vectors with NetVLAD ones.
  try {
    Localiser localiser(map, LocaliserOptions());
    ADD_FAILURE() << "a netvlad map was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("netvlad"), std::string::npos) << e.what();
  }
  // Features of another extractor (hloc's naming): named, and refused for queries.
  const std::string superpoint = JoinPath(dir_.path(), "feats-superpoint-n4096-r1024.h5");
  WriteH5(built, superpoint, global);
  options.features_path = superpoint;
  options.features_are_sift = false;
  options.global_path.clear();
  ASSERT_TRUE(ImportColmapModel(options, model_, &map, &error)) << error;
  EXPECT_EQ(map.backends.local.kind, "external");
  EXPECT_EQ(map.backends.local.name, "superpoint-n4096-r1024");
  EXPECT_EQ(map.backends.global.kind, "vlad");
  try {
    Localiser localiser(map, LocaliserOptions());
    ADD_FAILURE() << "a map of external local features was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("superpoint-n4096-r1024"), std::string::npos) << e.what();
  }
  // A model given for the built-in SIFT is refused too: it would not be used.
  options.features_are_sift = true;
  ASSERT_TRUE(ImportColmapModel(options, model_, &map, &error)) << error;
  LocaliserOptions with_model;
  with_model.backends.local_model = superpoint;
  EXPECT_THROW(Localiser(map, with_model), std::invalid_argument);
  EXPECT_NO_THROW(Localiser(map, LocaliserOptions()));
}

// The command-line tools: export (text, with h5 files), import, write a map that loads.
TEST(ColmapToolsTest, ExportThenImportThroughTheTools) {
  testing::TempDir dir;
  std::string error;
  const std::string map = JoinPath(dir.path(), "built.map");
  ASSERT_TRUE(WriteMap(map, BuiltMap(), &error)) << error;
  const std::string bin = AIR_HLOC_BIN_DIR;
  const std::string d = dir.path();
  const std::string exp = bin + "/air_hloc_export_colmap --map " + map + " --out " + d +
                          "/model --format txt --features " + d + "/feats.h5 --global " + d +
                          "/global-feats-vlad.h5 --half > /dev/null";
  ASSERT_EQ(std::system(exp.c_str()), 0) << exp;
  EXPECT_TRUE(FileExists(d + "/model/images.txt"));
  const std::string imp = bin + "/air_hloc_import --colmap " + d + "/model --features " + d +
                          "/feats.h5 --features-are-sift --out " + d +
                          "/imported.map --quiet > /dev/null";
  ASSERT_EQ(std::system(imp.c_str()), 0) << imp;
  Map imported;
  ASSERT_TRUE(ReadMap(d + "/imported.map", &imported, &error)) << error;
  ExpectSameStructure(BuiltMap(), imported);
  EXPECT_EQ(imported.points3d.size(), BuiltMap().points3d.size());
  // A clear failure and exit code 1 for a folder that is no model.
  const std::string bad = bin + "/air_hloc_import --colmap " + d + " --images " + d + " --out " +
                          d + "/x.map 2> " + d + "/err.txt";
  EXPECT_EQ(WEXITSTATUS(std::system(bad.c_str())), 1);
  std::string err;
  ASSERT_TRUE(ReadFileToString(d + "/err.txt", &err, &error));
  EXPECT_NE(err.find("is not a COLMAP model"), std::string::npos) << err;
}

}  // namespace
}  // namespace air_hloc
