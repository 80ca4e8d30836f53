// ONNX backends with the tiny fixed-weight models of scripts/make_test_onnx.py: the C++
// post-processing, the dense extractor against a C++ reference of the model, the global
// descriptor, a whole map built and localised with them, and refused mismatching models.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "air_hloc/eval/metrics.h"
#include "air_hloc/features/backend.h"
#include "air_hloc/features/onnx_features.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "support/onnx_reference.h"
#include "support/scene_recall.h"
#include "support/temp_dir.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

const std::string kDense = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/dense.onnx";
const std::string kGlobal = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/global.onnx";

// The models' input size and make_test_onnx.py's constants.
constexpr char kDenseConfig[] =
    "input_width=320\ninput_height=240\ncolor=gray\nmax_keypoints=512\nthreshold=0.02\n";
constexpr char kGlobalConfig[] =
    "input_width=320\ninput_height=240\ncolor=rgb\nmean=0.485,0.456,0.406\nstd=0.229,0.224,0.225\n";
constexpr double kGain = 400.0, kDustbin = 2.0;

OnnxConfig Config(const char* text) {
  OnnxConfig c;
  std::string error;
  EXPECT_TRUE(OnnxConfig::FromText(text, &c, &error)) << error;
  return c;
}

TEST(OnnxPostProcessingTest, CellLogitsSoftmaxAndDepthToSpace) {
  // 2 x 3 cells of 2 x 2 pixels: channel c of a cell is pixel (c / 2, c % 2); channel 4 is
  // the dustbin.
  const int cell = 2, h = 2, w = 3, channels = 5;
  std::vector<float> logits(channels * h * w, 0.0f);
  logits[3 * h * w + 1 * w + 2] = 3.0f;  // cell (1, 2), pixel (1, 1)
  logits[4 * h * w + 0] = 10.0f;         // cell (0, 0): dustbin wins
  const cv::Mat s = CellLogitsToScoreMap(logits.data(), channels, h, w, cell);
  ASSERT_EQ(s.rows, 4);
  ASSERT_EQ(s.cols, 6);
  const double e3 = std::exp(3.0);
  EXPECT_NEAR(s.at<float>(3, 5), e3 / (e3 + 4), 1e-6);
  EXPECT_NEAR(s.at<float>(2, 4), 1 / (e3 + 4), 1e-6);
  EXPECT_NEAR(s.at<float>(0, 0), 1 / (std::exp(10.0) + 4), 1e-6);
  EXPECT_NEAR(s.at<float>(0, 2), 0.2, 1e-6);  // all logits equal
}

TEST(OnnxPostProcessingTest, NmsBorderTopNAndThreshold) {
  cv::Mat s(20, 20, CV_32F, cv::Scalar(0));
  s.at<float>(5, 5) = 0.9f;
  s.at<float>(5, 7) = 0.8f;  // within radius 2 of a stronger one: suppressed
  s.at<float>(12, 12) = 0.7f;
  s.at<float>(12, 16) = 0.6f;  // radius 2 away from (12, 12)'s neighbourhood: kept
  s.at<float>(1, 10) = 0.95f;  // inside the border
  s.at<float>(15, 5) = 0.01f;  // below the threshold
  s.at<float>(8, 14) = 0.5f;
  s.at<float>(8, 15) = 0.5f;  // a tie: the first in row-major order stays
  std::vector<ScoredKeypoint> k = SelectKeypoints(s, 2, 3, 10, 0.05);
  ASSERT_EQ(k.size(), 4u);
  EXPECT_EQ(k[0].x, 5);
  EXPECT_EQ(k[0].y, 5);
  EXPECT_EQ(k[1].x, 12);
  EXPECT_EQ(k[2].x, 16);
  EXPECT_EQ(k[3].x, 14);
  EXPECT_EQ(k[3].y, 8);
  k = SelectKeypoints(s, 2, 3, 2, 0.05);
  EXPECT_EQ(k.size(), 2u);
}

TEST(OnnxPostProcessingTest, BilinearDescriptorSamplingIsNormalised) {
  // 2 channels on a 2 x 2 map for a 4 x 4 image: pixel (x, y) maps to ((x + 0.5) / 2 - 0.5).
  const std::vector<float> map = {1, 2, 3, 4, /*channel 1*/ 0, 0, 0, 0};
  DescriptorMatrix d = SampleDescriptors(map.data(), 2, 2, 2, 4, 4, {{1.5f, 1.5f, 1.0f}});
  ASSERT_EQ(d.rows(), 1);
  EXPECT_NEAR(d(0, 0), 1.0, 1e-6);  // (2.5) normalised, channel 1 is zero
  const std::vector<float> map2 = {1, 2, 3, 4, /*channel 1*/ 4, 3, 2, 1};
  d = SampleDescriptors(map2.data(), 2, 2, 2, 4, 4, {{1.5f, 1.5f, 1.0f}, {0.0f, 0.0f, 1.0f}});
  EXPECT_NEAR(d(0, 0), d(0, 1), 1e-6);  // both 2.5 at the centre
  EXPECT_NEAR(d.row(1).norm(), 1.0, 1e-6);
  EXPECT_NEAR(d(1, 1) / d(1, 0), 4.0, 1e-5);  // clamped to the corner: (1, 4)
}

TEST(OnnxConfigTest, ParsesValidatesAndRoundTrips) {
  OnnxConfig c = Config(kGlobalConfig);
  EXPECT_EQ(c.color, "rgb");
  EXPECT_EQ(c.mean.size(), 3u);
  OnnxConfig back;
  std::string error;
  ASSERT_TRUE(OnnxConfig::FromText(c.ToText(), &back, &error)) << error;
  EXPECT_EQ(back.ToText(), c.ToText());
  EXPECT_FALSE(OnnxConfig::FromText("input_widht=3\n", &back, &error));
  EXPECT_NE(error.find("unknown key 'input_widht'"), std::string::npos) << error;
  EXPECT_FALSE(OnnxConfig::FromText("color=gray\nmean=1,2,3\n", &back, &error));
  EXPECT_FALSE(OnnxConfig::FromText("std=0\n", &back, &error));
  EXPECT_FALSE(OnnxConfig::FromText("nms_radius=abc\n", &back, &error));
}

// make_test_onnx.py's dense model recomputed with OpenCV: grey / 255, a 9 x 9 zero-padded
// difference of Gaussians, squared, times the gain; 8 x 8 cells plus a constant dustbin.
cv::Mat ReferenceScoreMap(const cv::Mat& gray) {
  const cv::Mat response = testing::DogResponse(gray);
  const cv::Mat logits = response.mul(response) * kGain;
  cv::Mat scores(gray.size(), CV_32F);
  for (int cy = 0; cy < gray.rows / 8; ++cy) {
    for (int cx = 0; cx < gray.cols / 8; ++cx) {
      const cv::Mat cell = logits(cv::Rect(cx * 8, cy * 8, 8, 8));
      double top = kDustbin;
      cv::minMaxLoc(cell, nullptr, &top);
      top = std::max(top, kDustbin);
      cv::Mat e;
      cv::exp(cell - top, e);
      const double sum = cv::sum(e)[0] + std::exp(kDustbin - top);
      cv::Mat(e / sum).convertTo(scores(cv::Rect(cx * 8, cy * 8, 8, 8)), CV_32F);
    }
  }
  return scores;
}

cv::Mat SceneImage(int index, int width, int height) {
  const PosedImageSet& queries = testing::SmallSceneMap().queries;
  cv::Mat image = cv::imread(queries.images.at(index).image_path);
  cv::resize(image, image, cv::Size(width, height), 0, 0, cv::INTER_AREA);
  return image;
}

TEST(OnnxDenseTest, KeypointsMatchTheCppReference) {
  std::unique_ptr<OnnxDenseExtractor> extractor;
  std::string error;
  const OnnxConfig config = Config(kDenseConfig);
  ASSERT_TRUE(
      OnnxDenseExtractor::Create(kDense, config, DnnOptions(), "test_dense", &extractor, &error))
      << error;
  EXPECT_EQ(extractor->DescriptorDim(), 32);
  const cv::Mat image = SceneImage(0, 320, 240);
  LocalFeatures f;
  ASSERT_TRUE(extractor->Extract(image, &f, &error)) << error;
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  const std::vector<ScoredKeypoint> ref =
      SelectKeypoints(ReferenceScoreMap(gray), config.nms_radius, config.border,
                      config.max_keypoints, config.threshold);
  ASSERT_GE(ref.size(), 50u);
  ASSERT_GE(f.size(), 50);
  // Float rounding may swap near-equal neighbours; nearly all must agree exactly.
  int same = 0;
  for (const ScoredKeypoint& r : ref) {
    for (int k = 0; k < f.size(); ++k) {
      if (f.keypoints(k, 0) == r.x && f.keypoints(k, 1) == r.y) {
        ++same;
        break;
      }
    }
  }
  EXPECT_GE(same, 0.95 * ref.size()) << same << " of " << ref.size();
  EXPECT_LE(std::abs(f.size() - static_cast<int>(ref.size())), 0.05 * ref.size());
  ASSERT_EQ(f.descriptors.rows(), f.size());
  ASSERT_EQ(f.descriptors.cols(), 32);
  for (int k = 0; k < f.size(); ++k) EXPECT_NEAR(f.descriptors.row(k).norm(), 1.0, 1e-5);
  for (int k = 0; k < f.size(); ++k) {
    EXPECT_GE(f.keypoints(k, 0), config.border);
    EXPECT_LT(f.keypoints(k, 0), 320 - config.border);
  }

  // A full-size image: keypoints come back in its pixels, twice the model's.
  LocalFeatures big;
  cv::Mat image2x;
  cv::resize(image, image2x, cv::Size(640, 480), 0, 0, cv::INTER_NEAREST);
  ASSERT_TRUE(extractor->Extract(image2x, &big, &error)) << error;
  ASSERT_GT(big.size(), 0);
  EXPECT_NEAR(big.keypoints(0, 0), 2 * f.keypoints(0, 0) + 0.5, 1e-4);
}

TEST(OnnxGlobalTest, UnitVectorsThatTellImagesApart) {
  std::unique_ptr<OnnxGlobalDescriptor> global;
  std::string error;
  ASSERT_TRUE(OnnxGlobalDescriptor::Create(kGlobal, Config(kGlobalConfig), DnnOptions(), "test",
                                           &global, &error))
      << error;
  EXPECT_EQ(global->Dim(), 16 * 6 * 8);
  Eigen::VectorXf a, a2, b;
  ASSERT_TRUE(global->Compute(SceneImage(0, 640, 480), LocalFeatures(), &a, &error)) << error;
  ASSERT_TRUE(global->Compute(SceneImage(0, 640, 480), LocalFeatures(), &a2, &error)) << error;
  ASSERT_TRUE(global->Compute(SceneImage(10, 640, 480), LocalFeatures(), &b, &error)) << error;
  EXPECT_NEAR(a.norm(), 1.0, 1e-5);
  EXPECT_EQ(a, a2);
  EXPECT_LT(a.dot(b), 0.999);
}

TEST(OnnxGlobalTest, ModelsOpenCvCannotLoadFailClearly) {
  testing::TempDir dir;
  const std::string bad = JoinPath(dir.path(), "bad.onnx");
  testing::WriteText(bad, "not a protobuf");
  std::unique_ptr<OnnxGlobalDescriptor> global;
  std::string error;
  EXPECT_FALSE(OnnxGlobalDescriptor::Create(bad, OnnxConfig(), DnnOptions(), "x", &global, &error));
  EXPECT_NE(error.find("cannot load ONNX model " + bad), std::string::npos) << error;
  OnnxConfig wrong_output = Config(kGlobalConfig);
  wrong_output.output = "no_such_output";
  EXPECT_FALSE(
      OnnxGlobalDescriptor::Create(kGlobal, wrong_output, DnnOptions(), "x", &global, &error));
  EXPECT_NE(error.find("failed"), std::string::npos) << error;
}

// Recall at the loosest threshold.
double Recall(const Map& map, const LocaliserOptions& options) {
  return testing::SmallSceneRecalls(map, options).back();
}

TEST(OnnxEndToEndTest, MapBuiltWithOnnxBackendsLocalisesAndRefusesOtherModels) {
  PosedImageSet train;
  std::string error;
  ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTrain, &train, &error)) << error;
  MapBuilderOptions options;
  options.local_onnx = {kDense, kDenseConfig, "test_dense"};
  options.global_onnx = {kGlobal, kGlobalConfig, "test_global"};
  Map built;
  ASSERT_TRUE(BuildMap(options, train, &built, &error)) << error;
  EXPECT_EQ(built.backends.local.kind, "onnx_dense");
  EXPECT_EQ(built.backends.global.kind, "onnx");
  EXPECT_EQ(built.global_model, "test_global");
  EXPECT_EQ(built.backends.local.model_sha256.size(), 64u);
  testing::TempDir dir;
  const std::string path = JoinPath(dir.path(), "onnx.map");
  ASSERT_TRUE(WriteMap(path, built, &error)) << error;
  Map map;
  ASSERT_TRUE(ReadMap(path, &map, &error)) << error;
  EXPECT_TRUE(map.backends.local == built.backends.local);

  LocaliserOptions with_models;
  with_models.backends.local_model = kDense;
  with_models.backends.global_model = kGlobal;
  const double onnx_recall = Recall(map, with_models);
  const double sift_recall = Recall(testing::SmallSceneMap().map, LocaliserOptions());
  // Reported, not required to be good: random projections are weak descriptors.
  std::printf("recall at the loosest threshold: ONNX test models %.3f, SIFT/VLAD %.3f\n",
              onnx_recall, sift_recall);
  EXPECT_GT(onnx_recall, 0.0);

  // No model, or another one: refused, naming the map's SHA-256.
  EXPECT_THROW(Localiser(map, LocaliserOptions()), std::invalid_argument);
  const std::string other = JoinPath(dir.path(), "other.onnx");
  std::string bytes;
  ASSERT_TRUE(ReadFileToString(kDense, &bytes, &error));
  ASSERT_TRUE(WriteFileAtomically(other, bytes + " ", &error));
  LocaliserOptions wrong = with_models;
  wrong.backends.local_model = other;
  try {
    Localiser localiser(map, wrong);
    ADD_FAILURE() << "another model was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("is not the one the map was built with"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(map.backends.local.model_sha256), std::string::npos);
  }
  wrong = with_models;
  wrong.backends.global_model = kDense;
  EXPECT_THROW(Localiser(map, wrong), std::invalid_argument);
}

std::string RunCommand(const std::string& command, int* rc) {
  const std::string out = testing::MakeTempDir("air_hloc_onnx_cli_") + "/out.txt";
  *rc = WEXITSTATUS(std::system((command + " > " + out + " 2>&1").c_str()));
  std::string text, error;
  ReadFileToString(out, &text, &error);
  return text;
}

TEST(OnnxToolsTest, CheckModelBuildMapLocaliseAndEvaluate) {
  const std::string bin = AIR_HLOC_BIN_DIR;
  const std::string d = testing::MakeTempDir("air_hloc_onnx_tools_");
  testing::WriteText(d + "/dense.cfg", kDenseConfig);
  testing::WriteText(d + "/global.cfg", kGlobalConfig);
  int rc = 0;
  std::string out =
      RunCommand(bin + "/air_hloc_check_model " + kDense + " --config " + d + "/dense.cfg", &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("output scores: 1 x 65 x 30 x 40"), std::string::npos) << out;
  EXPECT_NE(out.find("output descriptors: 1 x 32 x 30 x 40"), std::string::npos) << out;
  testing::WriteText(d + "/bad.onnx", "garbage");
  out = RunCommand(bin + "/air_hloc_check_model " + d + "/bad.onnx", &rc);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("load: FAILED"), std::string::npos) << out;

  out = RunCommand(bin + "/air_hloc_build_map --dataset " + testing::SmallScene() + " --out " + d +
                       "/onnx.map --quiet --max-images 30 --local-onnx " + kDense +
                       " --local-onnx-config " + d + "/dense.cfg --global-onnx " + kGlobal +
                       " --global-onnx-config " + d + "/global.cfg --global-name netvlad",
                   &rc);
  ASSERT_EQ(rc, 0) << out;
  // The map's global descriptor is named netvlad: the eigenplaces preset warns.
  out = RunCommand(bin + "/air_hloc_localise --map " + d + "/onnx.map --dataset " +
                       testing::SmallScene() + " --out " + d + "/results.txt --mode fixed --quiet" +
                       " --local-model " + kDense + " --global-model " + kGlobal +
                       " --preset eigenplaces",
                   &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("warning: --preset eigenplaces"), std::string::npos) << out;
  out = RunCommand(
      bin + "/air_hloc_evaluate --results " + d + "/results.txt --dataset " + testing::SmallScene(),
      &rc);
  EXPECT_EQ(rc, 0) << out;
  std::printf("air_hloc_evaluate on the ONNX map:\n%s", out.c_str());
  // Without the models the localiser refuses to start.
  out = RunCommand(bin + "/air_hloc_localise --map " + d + "/onnx.map --dataset " +
                       testing::SmallScene() + " --out " + d + "/r2.txt --quiet",
                   &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("give that model (--local-model in the tools"), std::string::npos) << out;
}

}  // namespace
}  // namespace air_hloc
