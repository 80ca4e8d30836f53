// air_hloc_check_model: can this machine's engines load and run an ONNX model? For each
// engine built (cv::dnn always, ONNX Runtime where built) it prints the model's declared
// inputs and outputs where the engine exposes them, the test input it fed (sized from the
// configuration) and the outputs' shapes, or the engine's message (which names the failing
// node or operator) when it cannot. Exit code: 0 when the engine asked for with
// --dnn-engine (without it: any engine) runs the model, 1 when not, 2 on a usage error.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <iostream>

#include "air_hloc/features/onnx_engine.h"
#include "air_hloc/features/onnx_features.h"
#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

template <typename T>
std::string ShapeText(const T* dims, int count) {
  std::string s;
  for (int d = 0; d < count; ++d) {
    s += (d ? " x " : "") + (dims[d] < 0 ? std::string("?") : std::to_string(dims[d]));
  }
  return s.empty() ? "scalar" : s;
}

std::string ShapeText(const cv::Mat& m) { return ShapeText(m.size.p, m.dims); }

void PrintDeclared(const char* what, const std::vector<OnnxTensorInfo>& tensors) {
  for (const OnnxTensorInfo& t : tensors) {
    std::cout << "  declared " << what << " " << t.name << ": " << t.type << " "
              << ShapeText(t.shape.data(), static_cast<int>(t.shape.size())) << "\n";
  }
}

// The declared inputs and outputs; cv::dnn only knows the outputs' names.
std::vector<std::string> PrintDeclaredAndListOutputs(const OnnxEngine& engine) {
  std::vector<OnnxTensorInfo> inputs, outputs;
  const bool inputs_declared = engine.DeclaredInputs(&inputs);
  const bool declared = engine.DeclaredOutputs(&outputs) && inputs_declared;
  std::vector<std::string> names;
  for (const OnnxTensorInfo& t : outputs) names.push_back(t.name);
  if (declared) {
    PrintDeclared("input", inputs);
    PrintDeclared("output", outputs);
  } else {
    std::cout << "  declared inputs and outputs: not exposed by this engine (outputs named";
    for (const std::string& n : names) std::cout << " " << n;
    std::cout << ")\n";
  }
  return names;
}

// The outputs one engine gave.
struct EngineRun {
  std::vector<std::string> names;
  std::vector<cv::Mat> outputs;
};

// Loads and runs the model once on a fixed pseudo-random input in [0, 1) of the
// configuration's size; true when it runs.
bool CheckEngine(const std::string& model, const OnnxConfig& config, const DnnOptions& dnn,
                 EngineRun* run) {
  std::unique_ptr<OnnxEngine> engine;
  std::string error;
  const bool loaded = CreateOnnxEngine(model, dnn, &engine, &error);
  std::cout << "engine " << DnnEngineVersion(dnn.engine) << " (" << dnn.engine
            << (dnn.engine == "opencv" ? ", backend " + dnn.backend : std::string()) << ", target "
            << dnn.target << "):\n";
  if (!loaded) {
    std::cout << "  load: FAILED\n  " << error << "\n";
    return false;
  }
  std::cout << "  load: ok\n";
  const std::vector<std::string> outputs = PrintDeclaredAndListOutputs(*engine);
  const int channels = config.color == "gray" ? 1 : 3;
  const int size[4] = {1, channels, config.input_height, config.input_width};
  cv::Mat blob(4, size, CV_32F);
  cv::RNG(1).fill(blob, cv::RNG::UNIFORM, 0.0, 1.0);  // the same for every engine
  std::cout << "  input fed: float " << ShapeText(blob) << " (input_height x input_width from "
            << "the configuration)\n";
  std::vector<cv::Mat> outs;
  if (!engine->Run(blob, outputs, &outs, &error)) {
    std::cout << "  run: FAILED\n  " << error << "\n";
    return false;
  }
  for (size_t i = 0; i < outs.size(); ++i)
    std::cout << "  output " << outputs[i] << ": " << ShapeText(outs[i]) << "\n";
  std::cout << "  run: ok\n";
  *run = {outputs, outs};
  return true;
}

// Both engines' outputs of the same name side by side: the largest difference, against the
// largest value.
void Compare(const EngineRun& a, const EngineRun& b) {
  for (size_t i = 0; i < a.names.size(); ++i) {
    const auto at = std::find(b.names.begin(), b.names.end(), a.names[i]);
    if (at == b.names.end()) continue;
    const cv::Mat& x = a.outputs[i];
    const cv::Mat& y = b.outputs[at - b.names.begin()];
    std::cout << "compare output " << a.names[i] << ": ";
    if (x.total() != y.total()) {
      std::cout << "DIFFERENT sizes (" << ShapeText(x) << " against " << ShapeText(y) << ")\n";
      continue;
    }
    if (x.total() == 0) {
      std::cout << "empty on both\n";
      continue;
    }
    const cv::Mat fx = x.reshape(1, 1), fy = y.reshape(1, 1);
    std::cout << "max |opencv - onnxruntime| = " << cv::norm(fx, fy, cv::NORM_INF)
              << ", max |value| = " << cv::norm(fy, cv::NORM_INF);
    if (ShapeText(x) != ShapeText(y))
      std::cout << " (shapes " << ShapeText(x) << " against " << ShapeText(y) << ")";
    std::cout << "\n";
  }
}

struct Args {
  std::string model, config_path, engine;
  DnnOptions dnn;
};

int ParseArgs(int argc, char** argv, Args* a) {
  CLI::App app{
      "Check whether each ONNX engine built (cv::dnn; ONNX Runtime where built) can "
      "load and run an ONNX model before deploying it."};
  app.add_option("model", a->model, "ONNX file")->required();
  app.add_option("--config", a->config_path,
                 "backend configuration (key=value, docs/onnx.md): input size and colour of the "
                 "test input (default 640 x 480 grey)");
  app.add_option("--dnn-engine", a->engine,
                 "the engine whose result is the exit code: opencv or onnxruntime (default: "
                 "any engine that runs the model)");
  app.add_option("--dnn-backend", a->dnn.backend, "cv::dnn backend: opencv or cuda")
      ->capture_default_str();
  app.add_option("--dnn-target", a->dnn.target, "cpu, cuda or cuda_fp16")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  return -1;
}

int Run(const Args& a) {
  const std::string tool_error = "air_hloc_check_model: error: ";
  std::string error, text;
  OnnxConfig config;
  if (!a.config_path.empty() && (!ReadFileToString(a.config_path, &text, &error) ||
                                 !OnnxConfig::FromText(text, &config, &error))) {
    std::cerr << tool_error << error << "\n";
    return 2;
  }
  DnnOptions dnn = a.dnn;  // each engine in turn: its backend and target checked here
  try {
    dnn.Check();
  } catch (const std::invalid_argument& e) {
    std::cerr << tool_error << e.what() << "\n";
    return 2;
  }
  if (!a.engine.empty() && !IsDnnEngineName(a.engine)) {
    std::cerr << tool_error << "--dnn-engine must be opencv or onnxruntime, got '" << a.engine
              << "'\n";
    return 2;
  }
  // Each engine built: its result, and its outputs to compare.
  const std::vector<std::string> engines = {"opencv", "onnxruntime"};
  std::vector<EngineRun> runs(engines.size());
  std::vector<bool> ran(engines.size(), false);
  for (size_t e = 0; e < engines.size(); ++e) {
    if (engines[e] == "onnxruntime" && !OnnxRuntimeBuilt()) {
      std::cout << "engine onnxruntime: not built (CMake did not find onnxruntime; "
                   "docs/onnx.md)\n";
      continue;
    }
    dnn.engine = engines[e];
    ran[e] = CheckEngine(a.model, config, dnn, &runs[e]);
  }
  if (ran[0] && ran[1]) Compare(runs[0], runs[1]);
  const bool any = std::find(ran.begin(), ran.end(), true) != ran.end();
  const auto requested = std::find(engines.begin(), engines.end(), a.engine);
  return (a.engine.empty() ? any : ran[requested - engines.begin()]) ? 0 : 1;
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  air_hloc::Args args;
  const int rc = air_hloc::ParseArgs(argc, argv, &args);
  if (rc >= 0) return rc == 0 ? 0 : 2;  // --help, or CLI11's code for a usage error
  return air_hloc::Run(args);
}
