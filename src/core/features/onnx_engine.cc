// The engine options and the factory; the engines are onnx_engine_opencv.cc and
// onnx_engine_ort.cc (built with ONNX Runtime only).
#include "air_hloc/features/onnx_engine.h"

#include <stdexcept>

namespace air_hloc {
namespace {

constexpr char kNoOnnxRuntime[] =
    "dnn_engine onnxruntime, but this build has no ONNX Runtime (CMake did not find it; "
    "docs/onnx.md)";

}  // namespace

bool OnnxRuntimeBuilt() {
#ifdef AIR_HLOC_WITH_ONNXRUNTIME
  return true;
#else
  return false;
#endif
}

bool IsDnnEngineName(const std::string& name) { return name == "opencv" || name == "onnxruntime"; }

void DnnOptions::Check() const {
  if (!IsDnnEngineName(engine))
    throw std::invalid_argument("dnn_engine must be opencv or onnxruntime, got '" + engine + "'");
  if (engine == "onnxruntime" && !OnnxRuntimeBuilt()) throw std::invalid_argument(kNoOnnxRuntime);
  if (backend != "opencv" && backend != "cuda")
    throw std::invalid_argument("dnn_backend must be opencv or cuda, got '" + backend + "'");
  if (target != "cpu" && target != "cuda" && target != "cuda_fp16")
    throw std::invalid_argument("dnn_target must be cpu, cuda or cuda_fp16, got '" + target + "'");
}

std::string DnnEngineVersion(const std::string& engine) {
  if (engine == "opencv") return std::string("opencv-dnn ") + CV_VERSION;
  return OnnxRuntimeBuilt() ? "onnxruntime " + OnnxRuntimeLibraryVersion()
                            : "onnxruntime (not built)";
}

#ifndef AIR_HLOC_WITH_ONNXRUNTIME
std::string OnnxRuntimeLibraryVersion() { return ""; }

bool CreateOnnxRuntimeEngine(const std::string& model_path, const DnnOptions&,
                             std::unique_ptr<OnnxEngine>*, std::string* error) {
  *error = "cannot load ONNX model " + model_path + ": " + kNoOnnxRuntime;
  return false;
}
#endif

bool CreateOnnxEngine(const std::string& model_path, const DnnOptions& options,
                      std::unique_ptr<OnnxEngine>* engine, std::string* error) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    *error = "cannot load ONNX model " + model_path + ": " + e.what();
    return false;
  }
  if (options.engine == "onnxruntime")
    return CreateOnnxRuntimeEngine(model_path, options, engine, error);
  return CreateOpenCvEngine(model_path, options, engine, error);
}

}  // namespace air_hloc
