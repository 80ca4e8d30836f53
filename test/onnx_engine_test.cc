// The ONNX engines behind features/onnx_engine.h, with the generated models of
// scripts/make_test_onnx.py and scripts/make_op_models.py: the cv::dnn engine gives exactly
// what cv::dnn gives directly; a build without ONNX Runtime refuses that engine with a
// message saying so; with ONNX Runtime (scripts/check_onnxruntime.sh builds it) both
// engines give the same features, and ONNX Runtime runs a model that cv::dnn rejects;
// air_hloc_check_model's report and exit code.
#include "air_hloc/features/onnx_engine.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "air_hloc/features/onnx_features.h"
#include "air_hloc/features/onnx_sparse.h"
#include "air_hloc/localise/options.h"
#include "air_hloc/util/file_util.h"
#include "support/temp_dir.h"

namespace air_hloc {
namespace {

const std::string kDense = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/dense.onnx";
const std::string kGlobal = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/global.onnx";
const std::string kSparse = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/sparse.onnx";
const std::string kOps = AIR_HLOC_TEST_OP_DIR;
// Opset 13's Unsqueeze with its axes input [-1], as PyTorch exports x.unsqueeze(-1):
// cv::dnn 4.6 accepts only non-negative axes (parseUnsqueeze).
const std::string kNegativeUnsqueeze = kOps + "/Unsqueeze_negative_axis_opset13.onnx";

// A deterministic 1 x 1 x 240 x 320 input with structure (the dense model squares a
// difference of Gaussians: a constant input would give zeros).
cv::Mat TestBlob(int channels, int height, int width) {
  const int size[4] = {1, channels, height, width};
  cv::Mat blob(4, size, CV_32F);
  cv::randu(blob, 0.0f, 1.0f);
  return blob;
}

bool SameMat(const cv::Mat& a, const cv::Mat& b) {
  if (a.dims != b.dims || a.type() != b.type() || a.total() != b.total()) return false;
  for (int d = 0; d < a.dims; ++d) {
    if (a.size[d] != b.size[d]) return false;
  }
  return std::equal(a.ptr<float>(), a.ptr<float>() + a.total(), b.ptr<float>());
}

TEST(OnnxEngineTest, OpenCvEngineGivesWhatCvDnnGives) {
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  ASSERT_TRUE(CreateOnnxEngine(kDense, DnnOptions(), &engine, &error)) << error;
  EXPECT_EQ(engine->Name().rfind("opencv-dnn ", 0), 0u) << engine->Name();
  cv::theRNG().state = 7;
  const cv::Mat blob = TestBlob(1, 240, 320);
  std::vector<cv::Mat> outs;
  ASSERT_TRUE(engine->Run(blob, {"descriptors", "scores"}, &outs, &error)) << error;
  ASSERT_EQ(outs.size(), 2u);

  cv::dnn::Net net = cv::dnn::readNetFromONNX(kDense);
  net.setInput(blob);
  std::vector<cv::Mat> direct;
  net.forward(direct, std::vector<std::string>{"descriptors", "scores"});
  ASSERT_EQ(direct.size(), 2u);
  EXPECT_TRUE(SameMat(outs[0], direct[0]));  // in the order asked
  EXPECT_TRUE(SameMat(outs[1], direct[1]));
  EXPECT_EQ(outs[1].size[1], 65);
}

TEST(OnnxEngineTest, OpenCvEngineListsOutputNamesOnly) {
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  ASSERT_TRUE(CreateOnnxEngine(kDense, DnnOptions(), &engine, &error)) << error;
  std::vector<OnnxTensorInfo> inputs, outputs;
  EXPECT_FALSE(engine->DeclaredInputs(&inputs));
  EXPECT_TRUE(inputs.empty());
  EXPECT_FALSE(engine->DeclaredOutputs(&outputs));
  ASSERT_EQ(outputs.size(), 2u);
  // cv::dnn's order, not necessarily the file's.
  std::vector<std::string> names = {outputs[0].name, outputs[1].name};
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"descriptors", "scores"}));
  EXPECT_TRUE(outputs[0].shape.empty());
}

TEST(OnnxEngineTest, RefusesUnknownEngineAndMissingFile) {
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  DnnOptions options;
  options.engine = "tensorrt";
  EXPECT_FALSE(CreateOnnxEngine(kDense, options, &engine, &error));
  EXPECT_NE(error.find("dnn_engine must be opencv or onnxruntime, got 'tensorrt'"),
            std::string::npos)
      << error;
  EXPECT_FALSE(CreateOnnxEngine("/nonexistent/model.onnx", DnnOptions(), &engine, &error));
  EXPECT_NE(error.find("/nonexistent/model.onnx"), std::string::npos) << error;
  EXPECT_EQ(engine, nullptr);
}

TEST(OnnxEngineTest, OnnxRuntimeWithoutItIsRefusedClearly) {
  if (OnnxRuntimeBuilt()) GTEST_SKIP() << "this build has ONNX Runtime";
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  DnnOptions options;
  options.engine = "onnxruntime";
  EXPECT_FALSE(CreateOnnxEngine(kDense, options, &engine, &error));
  EXPECT_NE(error.find("this build has no ONNX Runtime"), std::string::npos) << error;
}

TEST(OnnxEngineTest, OnnxRuntimeWithoutItStopsTheLocaliserAtStartUp) {
  if (OnnxRuntimeBuilt()) GTEST_SKIP() << "this build has ONNX Runtime";
  // LocaliserOptions::Check() runs when the node and the CLI tools start, whatever the map.
  LocaliserOptions options;
  options.backends.dnn.engine = "onnxruntime";
  try {
    options.Check();
    ADD_FAILURE() << "onnxruntime accepted in a build without it";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("this build has no ONNX Runtime"), std::string::npos)
        << e.what();
  }
}

#define REQUIRE_ONNXRUNTIME()                                                                 \
  if (!OnnxRuntimeBuilt())                                                                    \
  GTEST_SKIP() << "built without ONNX Runtime (scripts/check_onnxruntime.sh builds one with " \
                  "it and runs this)"

DnnOptions Engine(const std::string& name) {
  DnnOptions options;
  options.engine = name;
  return options;
}

float MaxAbs(const cv::Mat& m) {
  return static_cast<float>(cv::norm(m.reshape(1, 1), cv::NORM_INF));
}

TEST(OnnxRuntimeEngineTest, DeclaresInputsAndOutputs) {
  REQUIRE_ONNXRUNTIME();
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  ASSERT_TRUE(CreateOnnxEngine(kDense, Engine("onnxruntime"), &engine, &error)) << error;
  EXPECT_EQ(engine->Name().rfind("onnxruntime 1.", 0), 0u) << engine->Name();
  std::vector<OnnxTensorInfo> inputs, outputs;
  ASSERT_TRUE(engine->DeclaredInputs(&inputs));
  ASSERT_TRUE(engine->DeclaredOutputs(&outputs));
  ASSERT_EQ(inputs.size(), 1u);
  EXPECT_EQ(inputs[0].name, "image");
  EXPECT_EQ(inputs[0].type, "float");
  EXPECT_EQ(inputs[0].shape, (std::vector<int64_t>{1, 1, 240, 320}));
  ASSERT_EQ(outputs.size(), 2u);
  EXPECT_EQ(outputs[0].name, "scores");
  EXPECT_EQ(outputs[0].shape, (std::vector<int64_t>{1, 65, 30, 40}));
  EXPECT_EQ(outputs[1].name, "descriptors");
  EXPECT_EQ(outputs[1].shape, (std::vector<int64_t>{1, 32, 30, 40}));
}

// Both engines' raw outputs on the same input: float32 kernels in another order, so they
// agree to rounding, 1e-5 of the largest value.
TEST(OnnxRuntimeEngineTest, RawOutputsAgreeWithOpenCv) {
  REQUIRE_ONNXRUNTIME();
  const struct {
    std::string model;
    int channels;
    std::vector<std::string> outputs;
  } cases[] = {{kDense, 1, {"scores", "descriptors"}}, {kGlobal, 3, {"global"}}};
  for (const auto& c : cases) {
    std::unique_ptr<OnnxEngine> cv_engine, ort_engine;
    std::string error;
    ASSERT_TRUE(CreateOnnxEngine(c.model, Engine("opencv"), &cv_engine, &error)) << error;
    ASSERT_TRUE(CreateOnnxEngine(c.model, Engine("onnxruntime"), &ort_engine, &error)) << error;
    cv::theRNG().state = 3;
    const cv::Mat blob = TestBlob(c.channels, 240, 320);
    std::vector<cv::Mat> a, b;
    ASSERT_TRUE(cv_engine->Run(blob, c.outputs, &a, &error)) << error;
    ASSERT_TRUE(ort_engine->Run(blob, c.outputs, &b, &error)) << error;
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].total(), b[i].total()) << c.outputs[i];
      const float scale = MaxAbs(b[i]);
      EXPECT_GT(scale, 0.0f) << c.outputs[i];
      EXPECT_LE(MaxAbs(a[i] - b[i]), 1e-5f * scale) << c.model << " " << c.outputs[i];
    }
  }
}

// A textured colour image: blurred noise, so that the DoG model finds many keypoints.
cv::Mat TexturedImage() {
  cv::Mat image(240, 320, CV_8UC3);
  cv::theRNG().state = 11;
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(255));
  cv::GaussianBlur(image, image, cv::Size(0, 0), 2.0);
  return image;
}

constexpr char kDenseConfig[] =
    "input_width=320\ninput_height=240\ncolor=gray\nmax_keypoints=512\n";
constexpr char kGlobalConfig[] =
    "input_width=320\ninput_height=240\ncolor=rgb\nmean=0.485,0.456,0.406\nstd=0.229,0.224,0.225\n";

OnnxConfig Config(const char* text) {
  OnnxConfig c;
  std::string error;
  EXPECT_TRUE(OnnxConfig::FromText(text, &c, &error)) << error;
  return c;
}

// How many of a's keypoints b has within `tolerance` px (either order: equal scores may
// be ranked either way), and the largest descriptor difference among those.
int PairedKeypoints(const LocalFeatures& a, const LocalFeatures& b, float tolerance,
                    float* worst_descriptor) {
  int paired = 0;
  *worst_descriptor = 0;
  for (int i = 0; i < a.keypoints.rows(); ++i) {
    for (int j = 0; j < b.keypoints.rows(); ++j) {
      if ((a.keypoints.row(i) - b.keypoints.row(j)).cwiseAbs().maxCoeff() > tolerance) continue;
      ++paired;
      *worst_descriptor = std::max(
          *worst_descriptor, (a.descriptors.row(i) - b.descriptors.row(j)).cwiseAbs().maxCoeff());
      break;
    }
  }
  return paired;
}

// The dense extractor through both engines: the same keypoints (positions exact: the score
// maps differ by rounding only, far below the gaps NMS and the threshold decide on here),
// descriptors within 1e-5 per component (they are L2-normalised).
TEST(OnnxRuntimeEngineTest, DenseFeaturesAgreeAcrossEngines) {
  REQUIRE_ONNXRUNTIME();
  std::unique_ptr<OnnxDenseExtractor> cv_dense, ort_dense;
  std::string error;
  const OnnxConfig config = Config(kDenseConfig);
  ASSERT_TRUE(OnnxDenseExtractor::Create(kDense, config, Engine("opencv"), "d", &cv_dense, &error))
      << error;
  ASSERT_TRUE(
      OnnxDenseExtractor::Create(kDense, config, Engine("onnxruntime"), "d", &ort_dense, &error))
      << error;
  const cv::Mat image = TexturedImage();
  LocalFeatures a, b;
  ASSERT_TRUE(cv_dense->Extract(image, &a, &error)) << error;
  ASSERT_TRUE(ort_dense->Extract(image, &b, &error)) << error;
  ASSERT_GT(a.keypoints.rows(), 100);
  ASSERT_EQ(a.keypoints.rows(), b.keypoints.rows());
  float worst = 0;
  const int paired = PairedKeypoints(a, b, 0.0f, &worst);
  std::printf("dense: %d of %d keypoints at the same position, descriptors within %g\n", paired,
              static_cast<int>(a.keypoints.rows()), worst);
  EXPECT_EQ(paired, a.keypoints.rows());
  EXPECT_LE(worst, 1e-5f);
}

// The sparse model's keypoints are soft-argmax positions, so they differ by rounding too.
TEST(OnnxRuntimeEngineTest, SparseFeaturesAgreeAcrossEngines) {
  REQUIRE_ONNXRUNTIME();
  std::unique_ptr<OnnxSparseExtractor> cv_sparse, ort_sparse;
  std::string error, text;
  OnnxConfig config;
  ASSERT_TRUE(
      ReadFileToString(std::string(AIR_HLOC_TEST_ONNX_DIR) + "/sparse.cfg", &text, &error) &&
      OnnxConfig::FromText(text, &config, &error))
      << error;
  ASSERT_TRUE(
      OnnxSparseExtractor::Create(kSparse, config, Engine("opencv"), "s", &cv_sparse, &error))
      << error;
  ASSERT_TRUE(
      OnnxSparseExtractor::Create(kSparse, config, Engine("onnxruntime"), "s", &ort_sparse, &error))
      << error;
  const cv::Mat image = TexturedImage();
  LocalFeatures a, b;
  ASSERT_TRUE(cv_sparse->Extract(image, &a, &error)) << error;
  ASSERT_TRUE(ort_sparse->Extract(image, &b, &error)) << error;
  ASSERT_GT(a.keypoints.rows(), 100);
  ASSERT_EQ(a.keypoints.rows(), b.keypoints.rows());
  float worst = 0;
  const int paired = PairedKeypoints(a, b, 1e-3f, &worst);
  std::printf("sparse: %d of %d keypoints within 1e-3 px, descriptors within %g\n", paired,
              static_cast<int>(a.keypoints.rows()), worst);
  EXPECT_EQ(paired, a.keypoints.rows());
  EXPECT_LE(worst, 1e-5f);
}

TEST(OnnxRuntimeEngineTest, GlobalDescriptorAgreesAcrossEngines) {
  REQUIRE_ONNXRUNTIME();
  std::unique_ptr<OnnxGlobalDescriptor> cv_global, ort_global;
  std::string error;
  const OnnxConfig config = Config(kGlobalConfig);
  ASSERT_TRUE(
      OnnxGlobalDescriptor::Create(kGlobal, config, Engine("opencv"), "g", &cv_global, &error))
      << error;
  ASSERT_TRUE(OnnxGlobalDescriptor::Create(kGlobal, config, Engine("onnxruntime"), "g", &ort_global,
                                           &error))
      << error;
  Eigen::VectorXf a, b;
  ASSERT_TRUE(cv_global->Compute(TexturedImage(), LocalFeatures(), &a, &error)) << error;
  ASSERT_TRUE(ort_global->Compute(TexturedImage(), LocalFeatures(), &b, &error)) << error;
  ASSERT_EQ(a.size(), b.size());
  EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(OnnxRuntimeEngineTest, RunsAModelOpenCvRejects) {
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  // cv::dnn fails at load, naming the node's operator and its importer's check.
  EXPECT_FALSE(CreateOnnxEngine(kNegativeUnsqueeze, Engine("opencv"), &engine, &error));
  EXPECT_NE(error.find("Unsqueeze"), std::string::npos) << error;
  EXPECT_NE(error.find("parseUnsqueeze"), std::string::npos) << error;
  REQUIRE_ONNXRUNTIME();
  ASSERT_TRUE(CreateOnnxEngine(kNegativeUnsqueeze, Engine("onnxruntime"), &engine, &error))
      << error;
  cv::theRNG().state = 5;
  const cv::Mat blob = TestBlob(1, 16, 16);
  std::vector<cv::Mat> outs;
  ASSERT_TRUE(engine->Run(blob, {"y"}, &outs, &error)) << error;
  ASSERT_EQ(outs.size(), 1u);
  ASSERT_EQ(outs[0].dims, 5);
  EXPECT_EQ(outs[0].size[4], 1);
  EXPECT_EQ(outs[0].size[3], 16);
  EXPECT_TRUE(
      std::equal(blob.ptr<float>(), blob.ptr<float>() + blob.total(), outs[0].ptr<float>()));
}

// TopK's int64 indices arrive as floats, and index the values it returns.
TEST(OnnxRuntimeEngineTest, IntegerOutputsAreConverted) {
  REQUIRE_ONNXRUNTIME();
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  ASSERT_TRUE(CreateOnnxEngine(kOps + "/TopK_opset13.onnx", Engine("onnxruntime"), &engine, &error))
      << error;
  cv::theRNG().state = 9;
  const cv::Mat blob = TestBlob(1, 16, 16);
  std::vector<cv::Mat> outs;
  ASSERT_TRUE(engine->Run(blob, {"y", "i"}, &outs, &error)) << error;
  ASSERT_EQ(outs[1].total(), 16u * 4);
  const float* x = blob.ptr<float>();
  for (int row = 0; row < 16; ++row) {
    for (int k = 0; k < 4; ++k) {
      const float index = outs[1].ptr<float>()[row * 4 + k];
      ASSERT_EQ(index, std::round(index));
      ASSERT_GE(index, 0);
      ASSERT_LT(index, 16);
      EXPECT_EQ(outs[0].ptr<float>()[row * 4 + k], x[row * 16 + static_cast<int>(index)]);
    }
  }
}

TEST(OnnxRuntimeEngineTest, FailuresNameTheEngineAndTheReason) {
  REQUIRE_ONNXRUNTIME();
  testing::TempDir dir;
  const std::string bad = JoinPath(dir.path(), "bad.onnx");
  testing::WriteText(bad, "not a protobuf");
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  EXPECT_FALSE(CreateOnnxEngine(bad, Engine("onnxruntime"), &engine, &error));
  EXPECT_NE(error.find("cannot load ONNX model " + bad + " with onnxruntime"), std::string::npos)
      << error;
  DnnOptions fp16 = Engine("onnxruntime");
  fp16.target = "cuda_fp16";
  EXPECT_FALSE(CreateOnnxEngine(kDense, fp16, &engine, &error));
  EXPECT_NE(error.find("cuda_fp16"), std::string::npos) << error;
  // The model declares 1 x 1 x 240 x 320: ORT names the input and the dimension.
  ASSERT_TRUE(CreateOnnxEngine(kDense, Engine("onnxruntime"), &engine, &error)) << error;
  std::vector<cv::Mat> outs;
  EXPECT_FALSE(engine->Run(TestBlob(1, 120, 160), {"scores"}, &outs, &error));
  EXPECT_NE(error.find("image"), std::string::npos) << error;
  EXPECT_NE(error.find("240"), std::string::npos) << error;
}

std::string RunCommand(const std::string& command, int* rc) {
  testing::TempDir dir;
  const std::string out = JoinPath(dir.path(), "out.txt");
  *rc = WEXITSTATUS(std::system((command + " > " + out + " 2>&1").c_str()));
  std::string text, error;
  ReadFileToString(out, &text, &error);
  return text;
}

bool Has(const std::string& text, const std::string& what) {
  return text.find(what) != std::string::npos;
}

TEST(CheckModelToolTest, ReportsEachEngineAndExitsByTheOneAsked) {
  const std::string tool = std::string(AIR_HLOC_BIN_DIR) + "/air_hloc_check_model ";
  const std::string cfg = " --config " + kOps + "/op.cfg";
  int rc = 0;
  std::string out = RunCommand(tool + kOps + "/Conv_opset13.onnx" + cfg, &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(Has(out, "engine opencv-dnn ")) << out;
  EXPECT_TRUE(Has(out, "input fed: float 1 x 1 x 16 x 16")) << out;
  EXPECT_TRUE(Has(out, "output y: 1 x 4 x 16 x 16")) << out;
  // cv::dnn rejects this one, naming the operator.
  out = RunCommand(tool + kNegativeUnsqueeze + cfg + " --dnn-engine opencv", &rc);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_TRUE(Has(out, "load: FAILED")) << out;
  EXPECT_TRUE(Has(out, "Unsqueeze")) << out;
  out = RunCommand(tool + kNegativeUnsqueeze + cfg, &rc);  // any engine
  if (!OnnxRuntimeBuilt()) {
    EXPECT_EQ(rc, 1) << out;
    EXPECT_TRUE(Has(out, "engine onnxruntime: not built")) << out;
    out = RunCommand(tool + kOps + "/Conv_opset13.onnx" + cfg + " --dnn-engine onnxruntime", &rc);
    EXPECT_EQ(rc, 1) << out;
    return;
  }
  EXPECT_EQ(rc, 0) << out;
  EXPECT_TRUE(Has(out, "declared input x: float 1 x 1 x 16 x 16")) << out;
  EXPECT_TRUE(Has(out, "declared output y: float 1 x 1 x 16 x 16 x 1")) << out;
  out = RunCommand(tool + kNegativeUnsqueeze + cfg + " --dnn-engine onnxruntime", &rc);
  EXPECT_EQ(rc, 0) << out;
  // ORT's CUDA provider, first thing in a fresh process: it loads, or (a CPU-only library,
  // as npm's) fails saying so, not with an error of ORT's logging.
  out = RunCommand(
      tool + kOps + "/Conv_opset13.onnx" + cfg + " --dnn-engine onnxruntime --dnn-target cuda",
      &rc);
  EXPECT_FALSE(Has(out, "DefaultLogger")) << out;
  if (rc != 0) EXPECT_TRUE(Has(out, "Cuda") || Has(out, "CUDA")) << out;
  // Both run the Conv model: their outputs side by side.
  out = RunCommand(tool + kOps + "/Conv_opset13.onnx" + cfg, &rc);
  EXPECT_TRUE(Has(out, "compare output y: max |opencv - onnxruntime| = ")) << out;
}

TEST(CheckModelToolTest, BadFileAndUsage) {
  const std::string tool = std::string(AIR_HLOC_BIN_DIR) + "/air_hloc_check_model ";
  testing::TempDir dir;
  const std::string bad = JoinPath(dir.path(), "bad.onnx");
  testing::WriteText(bad, "garbage");
  int rc = 0;
  std::string out = RunCommand(tool + bad, &rc);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_TRUE(Has(out, "load: FAILED")) << out;
  EXPECT_FALSE(Has(out, "run: ok")) << out;
  out = RunCommand(tool + kDense + " --dnn-engine tensorrt", &rc);
  EXPECT_EQ(rc, 2) << out;
  EXPECT_TRUE(Has(out, "--dnn-engine must be opencv or onnxruntime")) << out;
  out = RunCommand(tool, &rc);
  EXPECT_EQ(rc, 2) << out;
}

}  // namespace
}  // namespace air_hloc
