// The sparse ONNX extractor (features/onnx_sparse.h): its checks of a model's outputs on
// hand-made ones, scripts/make_test_onnx.py's sparse model against a C++ recomputation of
// its maths, and a map built with it (and the ONNX global model) localising the generated
// scene through air_hloc_build_map and air_hloc_localise, next to SIFT/VLAD's recall.
#include "air_hloc/features/onnx_sparse.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/features/backend.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "support/onnx_reference.h"
#include "support/scene_recall.h"
#include "support/temp_dir.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

const std::string kModels = AIR_HLOC_TEST_ONNX_DIR;
const std::string kSparse = kModels + "/sparse.onnx";

std::string ReadText(const std::string& path) {
  std::string text, error;
  EXPECT_TRUE(ReadFileToString(path, &text, &error)) << error;
  return text;
}

OnnxConfig Config(const std::string& text) {
  OnnxConfig c;
  std::string error;
  EXPECT_TRUE(OnnxConfig::FromText(text, &c, &error)) << error;
  return c;
}

// A CV_32F tensor of the given shape and values (row-major).
cv::Mat Tensor(const std::vector<int>& shape, const std::vector<float>& values) {
  cv::Mat m(static_cast<int>(shape.size()), shape.data(), CV_32F);
  EXPECT_EQ(m.total(), values.size());
  std::copy(values.begin(), values.end(), m.ptr<float>());
  return m;
}

// Four keypoints of a 16 x 8 input, 3-D descriptors.
struct Outputs {
  cv::Mat keypoints = Tensor({1, 4, 2}, {1, 1, 14, 7, 8.25f, 3.5f, -0.5f, 0});
  cv::Mat scores = Tensor({1, 4}, {0.1f, 0.9f, 0.5f, 0.01f});
  cv::Mat descriptors = Tensor({1, 4, 3}, {1, 0, 0, 0, 3, 4, 2, 2, 1, 5, 5, 5});
};

OnnxConfig SmallInput() {
  return Config("input_width=16\ninput_height=8\nthreshold=0.05\nmax_keypoints=2\n");
}

TEST(OnnxSparseOutputsTest, StrongestAboveThresholdInImagePixelsNormalised) {
  const Outputs o;
  LocalFeatures f;
  std::string error;
  // The image is twice the model input.
  ASSERT_TRUE(SparseFeaturesFromOutputs(SmallInput(), o.keypoints, o.scores, o.descriptors, 32, 16,
                                        &f, &error))
      << error;
  ASSERT_EQ(f.size(), 2);  // 0.9 and 0.5; 0.1 is cut by max_keypoints, 0.01 by the threshold
  EXPECT_FLOAT_EQ(f.keypoints(0, 0), (14 + 0.5f) * 2 - 0.5f);
  EXPECT_FLOAT_EQ(f.keypoints(0, 1), (7 + 0.5f) * 2 - 0.5f);
  EXPECT_FLOAT_EQ(f.keypoints(1, 0), (8.25f + 0.5f) * 2 - 0.5f);
  EXPECT_FLOAT_EQ(f.descriptors(0, 0), 0.0f);
  EXPECT_FLOAT_EQ(f.descriptors(0, 1), 0.6f);
  EXPECT_FLOAT_EQ(f.descriptors(0, 2), 0.8f);
  EXPECT_NEAR(f.descriptors(1, 0), 2.0f / 3, 1e-6);
  EXPECT_EQ(f.descriptors.cols(), 3);
  EXPECT_EQ(f.scales.size(), 2);

  // The same values without the batch dimension, scores as OpenCV shows a 1-D output
  // (N x 1), and descriptors D x N: the same features.
  OnnxConfig dn = SmallInput();
  dn.descriptor_layout = "dn";
  cv::Mat transposed;
  cv::transpose(o.descriptors.reshape(1, 4), transposed);
  LocalFeatures g;
  ASSERT_TRUE(SparseFeaturesFromOutputs(dn, o.keypoints.reshape(1, 4), o.scores.reshape(1, 4),
                                        transposed, 32, 16, &g, &error))
      << error;
  EXPECT_EQ(g.keypoints, f.keypoints);
  EXPECT_EQ(g.descriptors, f.descriptors);

  // No keypoint above the threshold: no features, not an error.
  OnnxConfig high = SmallInput();
  high.threshold = 2;
  ASSERT_TRUE(
      SparseFeaturesFromOutputs(high, o.keypoints, o.scores, o.descriptors, 32, 16, &g, &error));
  EXPECT_EQ(g.size(), 0);
  EXPECT_EQ(g.descriptors.cols(), 3);
  // A model with a dynamic N may find none at all.
  ASSERT_TRUE(SparseFeaturesFromOutputs(SmallInput(), Tensor({1, 0, 2}, {}), Tensor({1, 0}, {}),
                                        Tensor({1, 0, 3}, {}), 32, 16, &g, &error))
      << error;
  EXPECT_EQ(g.size(), 0);
  EXPECT_EQ(g.descriptors.cols(), 3);
}

// The error of SparseFeaturesFromOutputs, "" if it accepts the outputs.
std::string Refusal(const OnnxConfig& config, const cv::Mat& k, const cv::Mat& s,
                    const cv::Mat& d) {
  LocalFeatures f;
  std::string error;
  return SparseFeaturesFromOutputs(config, k, s, d, 32, 16, &f, &error) ? "" : error;
}

TEST(OnnxSparseOutputsTest, ShapesThatDoNotFitAreRefusedNamingTheOutput) {
  const Outputs o;
  const OnnxConfig c = SmallInput();
  std::string e = Refusal(c, Tensor({1, 2, 4}, std::vector<float>(8, 1)), o.scores, o.descriptors);
  EXPECT_NE(e.find("output 'keypoints' is 1 x 2 x 4; expected N x 2 or 1 x N x 2"),
            std::string::npos)
      << e;
  e = Refusal(c, Tensor({2, 4, 2}, std::vector<float>(16, 1)), o.scores, o.descriptors);
  EXPECT_NE(e.find("'keypoints' is 2 x 4 x 2"), std::string::npos) << e;  // a batch of 2
  e = Refusal(c, o.keypoints, Tensor({1, 5}, std::vector<float>(5, 1)), o.descriptors);
  EXPECT_NE(e.find("output 'scores' is 1 x 5; expected 4 scores"), std::string::npos) << e;
  e = Refusal(c, o.keypoints, Tensor({2, 2}, std::vector<float>(4, 1)), o.descriptors);
  EXPECT_NE(e.find("'scores' is 2 x 2"), std::string::npos) << e;
  e = Refusal(c, o.keypoints, o.scores, Tensor({1, 3, 4}, std::vector<float>(12, 1)));
  EXPECT_NE(e.find("output 'descriptors' is 1 x 3 x 4; with descriptor_layout=nd expected N x D "
                   "or 1 x N x D with N = 4"),
            std::string::npos)
      << e;
  OnnxConfig dn = c;
  dn.descriptor_layout = "dn";
  e = Refusal(dn, o.keypoints, o.scores, o.descriptors);
  EXPECT_NE(e.find("with descriptor_layout=dn expected D x N or 1 x D x N with N = 4"),
            std::string::npos)
      << e;
  EXPECT_EQ(Refusal(dn, o.keypoints, o.scores, Tensor({1, 3, 4}, std::vector<float>(12, 1))), "");
}

TEST(OnnxSparseOutputsTest, NonFiniteValuesAndKeypointsOutsideTheInputAreRefused) {
  const OnnxConfig c = SmallInput();
  Outputs o;
  o.descriptors.ptr<float>()[7] = NAN;
  std::string e = Refusal(c, o.keypoints, o.scores, o.descriptors);
  EXPECT_NE(e.find("output 'descriptors' has a non-finite value (element 7)"), std::string::npos)
      << e;
  o = Outputs();
  o.scores.ptr<float>()[3] = INFINITY;  // even one below the threshold's place
  e = Refusal(c, o.keypoints, o.scores, o.descriptors);
  EXPECT_NE(e.find("output 'scores' has a non-finite value"), std::string::npos) << e;
  o = Outputs();
  o.keypoints.ptr<float>()[0] = NAN;
  EXPECT_NE(Refusal(c, o.keypoints, o.scores, o.descriptors).find("'keypoints' has a non-finite"),
            std::string::npos);
  // Normalised coordinates, as some exports give: (-0.9, 0.8) is not an input pixel.
  o = Outputs();
  o.keypoints.ptr<float>()[6] = -0.9f;
  e = Refusal(c, o.keypoints, o.scores, o.descriptors);
  EXPECT_NE(e.find("keypoint 3 (-0.900000, 0.000000) of 'keypoints' is outside the 16 x 8 model "
                   "input; keypoints must be in input pixels"),
            std::string::npos)
      << e;
  o = Outputs();
  o.keypoints.ptr<float>()[3] = 7.6f;  // y of keypoint 1, past 8 - 0.5
  EXPECT_NE(Refusal(c, o.keypoints, o.scores, o.descriptors).find("outside"), std::string::npos);
}

TEST(OnnxSparseConfigTest, LayoutAndKeypointNamesRoundTrip) {
  OnnxConfig c = Config("keypoints=kpts\ndescriptor_layout=dn\n");
  EXPECT_EQ(c.keypoints, "kpts");
  OnnxConfig back = Config(c.ToText());
  EXPECT_EQ(back.descriptor_layout, "dn");
  EXPECT_EQ(back.keypoints, "kpts");
  std::string error;
  EXPECT_FALSE(OnnxConfig::FromText("descriptor_layout=nxd\n", &back, &error));
  EXPECT_NE(error.find("descriptor_layout must be nd or dn"), std::string::npos) << error;
}

// make_test_onnx.py's sparse model recomputed: per 8 x 8 cell of the squared DoG response E,
// the keypoint is sum softmax(gain E) * (x, y), its score max E, its descriptor the DCT
// terms of the zero-padded 16 x 16 patch around the cell (not normalised).
struct ReferenceCell {
  float x, y, score;
  Eigen::VectorXf descriptor;
};

std::vector<ReferenceCell> ReferenceSparse(const cv::Mat& gray) {
  const cv::Mat response = testing::DogResponse(gray);
  const cv::Mat energy = response.mul(response);
  cv::Mat image, padded;
  gray.convertTo(image, CV_64F, 1.0 / 255);
  cv::copyMakeBorder(image, padded, 4, 4, 4, 4, cv::BORDER_CONSTANT, 0);
  const int f = testing::kSparseFrequencies;
  std::vector<ReferenceCell> cells;
  for (int cy = 0; cy < gray.rows / 8; ++cy) {
    for (int cx = 0; cx < gray.cols / 8; ++cx) {
      const cv::Mat e = energy(cv::Rect(cx * 8, cy * 8, 8, 8));
      double top = 0, sum = 0, x = 0, y = 0;
      cv::minMaxLoc(e, nullptr, &top);
      for (int p = 0; p < 64; ++p) {
        const double w = std::exp(testing::kSparseSoftmaxGain * (e.at<double>(p / 8, p % 8) - top));
        sum += w;
        x += w * (p % 8);
        y += w * (p / 8);
      }
      ReferenceCell cell{static_cast<float>(cx * 8 + x / sum), static_cast<float>(cy * 8 + y / sum),
                         static_cast<float>(top), Eigen::VectorXf(f * f - 1)};
      const cv::Mat patch = padded(cv::Rect(cx * 8, cy * 8, 16, 16));
      for (int v = 0, d = 0; v < f; ++v) {
        for (int u = 0; u < f; ++u) {
          if (u == 0 && v == 0) continue;
          double dot = 0;
          for (int py = 0; py < 16; ++py) {
            for (int px = 0; px < 16; ++px) {
              dot += patch.at<double>(py, px) * std::cos(M_PI * (px + 0.5) * u / 16) *
                     std::cos(M_PI * (py + 0.5) * v / 16);
            }
          }
          cell.descriptor(d++) = static_cast<float>(dot);
        }
      }
      cells.push_back(cell);
    }
  }
  return cells;
}

cv::Mat SceneImage(int index) {
  const PosedImageSet& queries = testing::SmallSceneMap().queries;
  cv::Mat image = cv::imread(queries.images.at(index).image_path);
  cv::resize(image, image, cv::Size(320, 240), 0, 0, cv::INTER_AREA);
  return image;
}

TEST(OnnxSparseTest, KeypointsScoresAndDescriptorsMatchTheCppReference) {
  const OnnxConfig config = Config(ReadText(kModels + "/sparse.cfg"));
  std::unique_ptr<OnnxSparseExtractor> extractor;
  std::string error;
  ASSERT_TRUE(
      OnnxSparseExtractor::Create(kSparse, config, DnnOptions(), "test_sparse", &extractor, &error))
      << error;
  EXPECT_EQ(extractor->DescriptorDim(), 35);
  const cv::Mat image = SceneImage(0);
  LocalFeatures f;
  ASSERT_TRUE(extractor->Extract(image, &f, &error)) << error;
  cv::Mat gray;
  cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  const std::vector<ReferenceCell> ref = ReferenceSparse(gray);
  int above = 0;
  for (const ReferenceCell& c : ref) above += c.score >= config.threshold;
  // Enough cells pass for the cap to apply, and the test is not vacuous.
  ASSERT_GT(above, config.max_keypoints);
  ASSERT_EQ(f.size(), config.max_keypoints);
  std::vector<float> kept_scores;
  for (int k = 0; k < f.size(); ++k) {
    SCOPED_TRACE(k);
    // The keypoint's cell: soft-argmax stays inside it.
    const int cx = static_cast<int>(f.keypoints(k, 0) / 8),
              cy = static_cast<int>(f.keypoints(k, 1) / 8);
    const ReferenceCell& r = ref.at(cy * (gray.cols / 8) + cx);
    EXPECT_NEAR(f.keypoints(k, 0), r.x, 1e-3);
    EXPECT_NEAR(f.keypoints(k, 1), r.y, 1e-3);
    EXPECT_NEAR(f.descriptors.row(k).norm(), 1.0, 1e-5);
    EXPECT_GT(f.descriptors.row(k).dot(r.descriptor.normalized()), 0.99999);
    kept_scores.push_back(r.score);
  }
  // The strongest max_keypoints, in order (float rounding may swap near-equal ones).
  std::vector<float> all;
  for (const ReferenceCell& c : ref) all.push_back(c.score);
  std::sort(all.rbegin(), all.rend());
  const float cut = all[config.max_keypoints - 1];
  for (size_t k = 0; k < kept_scores.size(); ++k) EXPECT_GE(kept_scores[k], cut * (1 - 1e-4)) << k;
  for (size_t k = 1; k < kept_scores.size(); ++k)
    EXPECT_GE(kept_scores[k - 1], kept_scores[k] * (1 - 1e-4)) << k;

  // A full-size image comes back in its own pixels: twice the model input's, plus 0.5.
  LocalFeatures big;
  cv::Mat image2x;
  cv::resize(image, image2x, cv::Size(640, 480), 0, 0, cv::INTER_NEAREST);
  ASSERT_TRUE(extractor->Extract(image2x, &big, &error)) << error;
  ASSERT_EQ(big.size(), f.size());
  EXPECT_NEAR(big.keypoints(0, 0), 2 * f.keypoints(0, 0) + 0.5, 1e-3);
  EXPECT_NEAR(big.keypoints(0, 1), 2 * f.keypoints(0, 1) + 0.5, 1e-3);
}

TEST(OnnxSparseTest, OtherLayoutsOfTheSameOutputsGiveTheSameFeatures) {
  const std::string base = ReadText(kModels + "/sparse.cfg");
  std::unique_ptr<OnnxSparseExtractor> a, b, wrong;
  std::string error;
  ASSERT_TRUE(OnnxSparseExtractor::Create(kSparse, Config(base), DnnOptions(), "a", &a, &error))
      << error;
  const OnnxConfig other = Config(base +
                                  "keypoints=keypoints_unbatched\ndescriptors=descriptors_dn\n"
                                  "descriptor_layout=dn\n");
  ASSERT_TRUE(OnnxSparseExtractor::Create(kSparse, other, DnnOptions(), "b", &b, &error)) << error;
  LocalFeatures fa, fb;
  ASSERT_TRUE(a->Extract(SceneImage(5), &fa, &error)) << error;
  ASSERT_TRUE(b->Extract(SceneImage(5), &fb, &error)) << error;
  ASSERT_GT(fa.size(), 0);
  EXPECT_EQ(fa.keypoints, fb.keypoints);
  EXPECT_EQ(fa.descriptors, fb.descriptors);

  // D x N read as N x D: refused when the extractor is made, naming the output and shape.
  const OnnxConfig mislabelled = Config(base + "descriptors=descriptors_dn\n");
  EXPECT_FALSE(
      OnnxSparseExtractor::Create(kSparse, mislabelled, DnnOptions(), "w", &wrong, &error));
  EXPECT_NE(error.find(kSparse + ": ONNX sparse model: output 'descriptors_dn' is 1 x 35 x 1200; "
                                 "with descriptor_layout=nd"),
            std::string::npos)
      << error;
  // The dense model has no keypoint output.
  EXPECT_FALSE(OnnxSparseExtractor::Create(kModels + "/dense.onnx", Config(base), DnnOptions(), "w",
                                           &wrong, &error));
  EXPECT_NE(error.find("failed"), std::string::npos) << error;
}

std::string RunCommand(const std::string& command, int* rc) {
  const std::string out = testing::MakeTempDir("air_hloc_sparse_cli_") + "/out.txt";
  *rc = WEXITSTATUS(std::system((command + " > " + out + " 2>&1").c_str()));
  std::string text, error;
  ReadFileToString(out, &text, &error);
  return text;
}

// Recall at each of DefaultRecallThresholds() of a results file on the small scene.
std::vector<double> ResultsRecalls(const std::string& results_path) {
  std::vector<PoseResult> results;
  std::vector<PoseError> errors;
  std::string error;
  EXPECT_TRUE(ReadResults(results_path, &results, &error)) << error;
  EXPECT_TRUE(ComputePoseErrors(results, testing::SmallSceneMap().queries, &errors, &error))
      << error;
  return Summarise(errors, DefaultRecallThresholds()).recalls;
}

TEST(OnnxSparseEndToEndTest, BuildMapAndLocaliseThroughTheToolsNextToSift) {
  const std::string bin = AIR_HLOC_BIN_DIR;
  const std::string d = testing::MakeTempDir("air_hloc_sparse_tools_");
  const std::string scene = testing::SmallScene();
  const std::string models =
      " --local-model " + kSparse + " --global-model " + kModels + "/global.onnx";
  int rc = 0;
  std::string out = RunCommand(bin + "/air_hloc_build_map --dataset " + scene + " --out " + d +
                                   "/sparse.map --quiet --local-onnx " + kSparse +
                                   " --local-onnx-kind sparse --local-onnx-config " + kModels +
                                   "/sparse.cfg --global-onnx " + kModels +
                                   "/global.onnx --global-onnx-config " + kModels + "/global.cfg",
                               &rc);
  ASSERT_EQ(rc, 0) << out;
  Map map;
  std::string error;
  ASSERT_TRUE(ReadMap(d + "/sparse.map", &map, &error)) << error;
  EXPECT_EQ(map.backends.local.kind, "onnx_sparse");
  EXPECT_EQ(map.backends.local.name, "onnx_sparse");
  std::string sha;
  ASSERT_TRUE(FileSha256(kSparse, &sha, &error)) << error;
  EXPECT_EQ(map.backends.local.model_sha256, sha);
  EXPECT_NE(map.backends.local.config.find("descriptor_layout=nd"), std::string::npos);

  out = RunCommand(bin + "/air_hloc_localise --map " + d + "/sparse.map --dataset " + scene +
                       " --out " + d + "/results.txt --mode fixed --quiet" + models,
                   &rc);
  ASSERT_EQ(rc, 0) << out;
  const std::vector<double> sparse = ResultsRecalls(d + "/results.txt");
  const std::vector<double> sift = testing::SmallSceneRecalls(testing::SmallSceneMap().map);
  std::printf(
      "recall at (0.25 m, 2 deg) / (0.5 m, 5 deg) / (5 m, 10 deg): ONNX sparse + global "
      "%.2f / %.2f / %.2f, SIFT/VLAD %.2f / %.2f / %.2f\n",
      sparse[0], sparse[1], sparse[2], sift[0], sift[1], sift[2]);
  // The DCT descriptors are weak and the keypoints one per cell: the floor is well under what
  // they give, but a broken coordinate mapping or descriptor layout gives about 0.
  EXPECT_GE(sparse[0], 0.8);

  // The dense model's file for the sparse map: refused, naming both digests.
  out = RunCommand(bin + "/air_hloc_localise --map " + d + "/sparse.map --dataset " + scene +
                       " --out " + d + "/r2.txt --quiet --local-model " + kModels +
                       "/dense.onnx --global-model " + kModels + "/global.onnx",
                   &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("is not the one the map was built with (SHA-256 " + sha + ")"),
            std::string::npos)
      << out;
}

}  // namespace
}  // namespace air_hloc
