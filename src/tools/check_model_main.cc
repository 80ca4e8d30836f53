// air_hloc_check_model: can this machine's engines load and run an ONNX model? Prints the
// outputs' shapes for one blank input, or the engine's message (which names the failing
// node or operator) when it cannot.
#include <CLI/CLI.hpp>
#include <iostream>
#include <opencv2/dnn.hpp>

#include "air_hloc/features/onnx_features.h"
#include "air_hloc/util/file_util.h"

namespace {

std::string Shape(const cv::Mat& m) {
  std::string s;
  for (int d = 0; d < m.dims; ++d) s += (d ? " x " : "") + std::to_string(m.size[d]);
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Check that OpenCV's cv::dnn can load and run an ONNX model before deploying it."};
  std::string model, config_path;
  DnnOptions dnn;
  app.add_option("model", model, "ONNX file")->required();
  app.add_option("--config", config_path,
                 "backend configuration (key=value, docs/onnx.md): input size and colour of the "
                 "test input (default 640 x 480 grey)");
  app.add_option("--dnn-backend", dnn.backend, "opencv or cuda")->capture_default_str();
  app.add_option("--dnn-target", dnn.target, "cpu, cuda or cuda_fp16")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  const std::string tool_error = "air_hloc_check_model: error: ";
  std::string error, text;
  OnnxConfig config;
  if (!config_path.empty() && (!ReadFileToString(config_path, &text, &error) ||
                               !OnnxConfig::FromText(text, &config, &error))) {
    std::cerr << tool_error << error << "\n";
    return 2;
  }
  try {
    dnn.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << tool_error << e.what() << "\n";
    return 2;
  }
  const int channels = config.color == "gray" ? 1 : 3;
  std::cout << "engine opencv-dnn " << CV_VERSION << " (" << dnn.backend << "/" << dnn.target
            << "):\n";
  cv::dnn::Net net;
  try {
    net = cv::dnn::readNetFromONNX(model);
  } catch (const std::exception& e) {
    std::cout << "  load: FAILED\n" << e.what() << "\n";
    return 1;
  }
  std::cout << "  load: ok, " << net.getLayerNames().size() << " layers\n";
  const std::vector<std::string> outputs = net.getUnconnectedOutLayersNames();
  try {
    net.setPreferableBackend(dnn.backend == "cuda" ? cv::dnn::DNN_BACKEND_CUDA
                                                   : cv::dnn::DNN_BACKEND_OPENCV);
    net.setPreferableTarget(dnn.target == "cuda"        ? cv::dnn::DNN_TARGET_CUDA
                            : dnn.target == "cuda_fp16" ? cv::dnn::DNN_TARGET_CUDA_FP16
                                                        : cv::dnn::DNN_TARGET_CPU);
    const int size[4] = {1, channels, config.input_height, config.input_width};
    net.setInput(cv::Mat(4, size, CV_32F, cv::Scalar(0.5)));
    std::vector<cv::Mat> outs;
    net.forward(outs, outputs);
    std::cout << "  input: 1 x " << channels << " x " << config.input_height << " x "
              << config.input_width << "\n";
    for (size_t i = 0; i < outs.size(); ++i)
      std::cout << "  output " << outputs[i] << ": " << Shape(outs[i]) << "\n";
  } catch (const std::exception& e) {
    std::cout << "  run: FAILED\n" << e.what() << "\n";
    return 1;
  }
  std::cout << "  run: ok\n";
#ifdef AIR_HLOC_WITH_ONNXRUNTIME
  std::cout << "engine onnxruntime: built, not checked by this tool yet\n";
#else
  std::cout << "engine onnxruntime: not built (CMake did not find onnxruntime)\n";
#endif
  return 0;
}
