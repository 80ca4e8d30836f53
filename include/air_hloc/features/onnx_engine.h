// The engine that runs an ONNX model for the ONNX backends (features/onnx_features.h):
// OpenCV's cv::dnn (always built) or ONNX Runtime (built only where CMake finds its C++
// API). Both take one NCHW float blob and give the named outputs as float tensors, so the
// backends' pre- and post-processing is the same whichever engine runs the model. The
// engine is a run-time choice: the map stores the model's SHA-256, not the engine.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace air_hloc {

// dnn_engine / dnn_backend / dnn_target options.
struct DnnOptions {
  std::string engine = "opencv";   // opencv (cv::dnn), onnxruntime (builds with it only)
  std::string backend = "opencv";  // cv::dnn: opencv, cuda (OpenCV built with CUDA, as on JetPack)
  std::string target = "cpu";      // cpu, cuda, cuda_fp16 (onnxruntime: cpu, cuda)
  // Throws std::invalid_argument, also for onnxruntime in a build without it, so that a
  // front end asking for it stops at start-up.
  void Check() const;
};

// "opencv" or "onnxruntime".
bool IsDnnEngineName(const std::string& name);
// Whether this build has the ONNX Runtime engine.
bool OnnxRuntimeBuilt();
// "opencv-dnn 4.6.0", "onnxruntime 1.21.0" (the library's version), "onnxruntime (not
// built)": what OnnxEngine::Name() gives, also without a model.
std::string DnnEngineVersion(const std::string& engine);

// A declared input or output of a model.
struct OnnxTensorInfo {
  std::string name;
  std::string type;            // "float", "int64", ...
  std::vector<int64_t> shape;  // -1 (or a symbolic name's) for a dynamic dimension
};

class OnnxEngine {
 public:
  virtual ~OnnxEngine() = default;
  // DnnEngineVersion() of the engine.
  virtual std::string Name() const = 0;
  // The model's declared inputs and outputs; false where the engine does not expose them
  // (cv::dnn: then only the outputs' names are listed, without type or shape).
  virtual bool DeclaredInputs(std::vector<OnnxTensorInfo>* inputs) const = 0;
  virtual bool DeclaredOutputs(std::vector<OnnxTensorInfo>* outputs) const = 0;
  // Feeds `blob` (CV_32F, N-dimensional) to the model's first input and returns the named
  // outputs as CV_32F N-dimensional Mats (integer outputs converted), in the order asked.
  // False with the engine's message, which names the failing node or operator. Safe to call
  // from several threads (cv::dnn's forward is serialised).
  virtual bool Run(const cv::Mat& blob, const std::vector<std::string>& output_names,
                   std::vector<cv::Mat>* outputs, std::string* error) const = 0;
};

// Loads a model with options.engine; false with a message naming the file and the engine's
// reason (or that this build lacks the engine).
bool CreateOnnxEngine(const std::string& model_path, const DnnOptions& options,
                      std::unique_ptr<OnnxEngine>* engine, std::string* error);

// The engine implementations, for CreateOnnxEngine and tests.
bool CreateOpenCvEngine(const std::string& model_path, const DnnOptions& options,
                        std::unique_ptr<OnnxEngine>* engine, std::string* error);
bool CreateOnnxRuntimeEngine(const std::string& model_path, const DnnOptions& options,
                             std::unique_ptr<OnnxEngine>* engine, std::string* error);
std::string OnnxRuntimeLibraryVersion();  // "1.31.1"; empty where not built

}  // namespace air_hloc
