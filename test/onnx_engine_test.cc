// The ONNX engines behind features/onnx_engine.h, with the generated models of
// scripts/make_test_onnx.py: the cv::dnn engine gives exactly what cv::dnn gives directly,
// and a build without ONNX Runtime refuses that engine with a message saying so.
#include "air_hloc/features/onnx_engine.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <opencv2/dnn.hpp>

namespace air_hloc {
namespace {

const std::string kDense = std::string(AIR_HLOC_TEST_ONNX_DIR) + "/dense.onnx";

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

}  // namespace
}  // namespace air_hloc
