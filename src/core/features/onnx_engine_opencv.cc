// The cv::dnn engine: OpenCV's ONNX importer, always built.
#include <opencv2/dnn.hpp>

#include "air_hloc/features/onnx_engine.h"
#include "air_hloc/util/mutex.h"

namespace air_hloc {
namespace {

class OpenCvEngine : public OnnxEngine {
 public:
  bool Load(const std::string& path, const DnnOptions& dnn, std::string* error) {
    MutexLock lock(&mutex_);
    try {
      net_ = cv::dnn::readNetFromONNX(path);
      net_.setPreferableBackend(dnn.backend == "cuda" ? cv::dnn::DNN_BACKEND_CUDA
                                                      : cv::dnn::DNN_BACKEND_OPENCV);
      net_.setPreferableTarget(dnn.target == "cuda"        ? cv::dnn::DNN_TARGET_CUDA
                               : dnn.target == "cuda_fp16" ? cv::dnn::DNN_TARGET_CUDA_FP16
                                                           : cv::dnn::DNN_TARGET_CPU);
      output_names_ = net_.getUnconnectedOutLayersNames();
    } catch (const std::exception& e) {
      *error = "cannot load ONNX model " + path + ": " + e.what();
      return false;
    }
    path_ = path;
    return true;
  }

  std::string Name() const override { return DnnEngineVersion("opencv"); }
  // cv::dnn does not say what the model declares; its outputs' names are all it knows.
  bool DeclaredInputs(std::vector<OnnxTensorInfo>* inputs) const override {
    inputs->clear();
    return false;
  }
  bool DeclaredOutputs(std::vector<OnnxTensorInfo>* outputs) const override {
    outputs->clear();
    for (const std::string& name : output_names_) outputs->push_back({name, "", {}});
    return false;
  }

  bool Run(const cv::Mat& blob, const std::vector<std::string>& names, std::vector<cv::Mat>* outs,
           std::string* error) const override {
    if (names.empty()) {  // cv::dnn's forward crashes on an empty list
      *error = "ONNX model " + path_ + ": no outputs asked for";
      return false;
    }
    MutexLock lock(&mutex_);
    try {
      net_.setInput(blob);
      net_.forward(*outs, names);
    } catch (const std::exception& e) {
      *error = "ONNX model " + path_ + " failed: " + e.what();
      return false;
    }
    return true;
  }

 private:
  // cv::dnn::Net::forward is not reentrant, and concurrent Localise calls share the net.
  mutable Mutex mutex_;
  mutable cv::dnn::Net net_ GUARDED_BY(mutex_);
  std::vector<std::string> output_names_;
  std::string path_;
};

}  // namespace

bool CreateOpenCvEngine(const std::string& model_path, const DnnOptions& options,
                        std::unique_ptr<OnnxEngine>* engine, std::string* error) {
  auto e = std::make_unique<OpenCvEngine>();
  if (!e->Load(model_path, options, error)) return false;
  *engine = std::move(e);
  return true;
}

}  // namespace air_hloc
