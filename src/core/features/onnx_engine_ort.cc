// The ONNX Runtime engine, built where CMake finds onnxruntime's C++ API (docs/onnx.md).
// ORT's C API is versioned: the library hands out the function table of the headers'
// version (ORT_API_VERSION) if it is at least that new, so headers of one release work with
// a newer library. The table is fetched by hand, so that a library older than the headers is
// a clear error instead of a null table.
#define ORT_API_MANUAL_INIT
#include <onnxruntime_cxx_api.h>
#undef ORT_API_MANUAL_INIT

#include <mutex>

#include "air_hloc/features/onnx_engine.h"

namespace air_hloc {
namespace {

bool InitOrtApi(std::string* error) {
  static const OrtApi* api = nullptr;
  static std::once_flag once;
  std::call_once(once, [] {
    api = OrtGetApiBase()->GetApi(ORT_API_VERSION);
    if (api) Ort::InitApi(api);
  });
  if (!api) {
    *error = std::string("libonnxruntime ") + OrtGetApiBase()->GetVersionString() +
             " is older than the headers this was built with (C API version " +
             std::to_string(ORT_API_VERSION) + ")";
  }
  return api != nullptr;
}

// One environment per process (ORT's logging and thread pools).
Ort::Env& OrtEnv() {
  static Ort::Env env(ORT_LOGGING_LEVEL_WARNING, "air_hloc");
  return env;
}

std::string ElementTypeName(ONNXTensorElementDataType type) {
  switch (type) {
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT:
      return "float";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT16:
      return "float16";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_DOUBLE:
      return "double";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT64:
      return "int64";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT32:
      return "int32";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT8:
      return "int8";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_UINT8:
      return "uint8";
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_BOOL:
      return "bool";
    default:
      return "type " + std::to_string(static_cast<int>(type));
  }
}

OnnxTensorInfo Describe(const std::string& name, const Ort::TypeInfo& info) {
  OnnxTensorInfo out;
  out.name = name;
  if (info.GetONNXType() != ONNX_TYPE_TENSOR) {
    out.type = "non-tensor";
    return out;
  }
  const auto tensor = info.GetTensorTypeAndShapeInfo();
  out.type = ElementTypeName(tensor.GetElementType());
  out.shape = tensor.GetShape();
  return out;
}

template <typename T>
void ConvertTo32F(const Ort::Value& value, size_t count, float* out) {
  const T* in = value.GetTensorData<T>();
  for (size_t i = 0; i < count; ++i) out[i] = static_cast<float>(in[i]);
}

// A tensor as a CV_32F Mat of its shape (rank 0 and 1 as 1 x N: a Mat has 2 dims or more).
bool ToMat(const std::string& name, const Ort::Value& value, cv::Mat* mat, std::string* error) {
  const auto info = value.GetTensorTypeAndShapeInfo();
  std::vector<int> size;
  for (int64_t d : info.GetShape()) size.push_back(static_cast<int>(d));
  if (size.size() < 2) size.insert(size.begin(), 2 - size.size(), 1);
  mat->create(static_cast<int>(size.size()), size.data(), CV_32F);
  const size_t count = info.GetElementCount();
  float* out = reinterpret_cast<float*>(mat->data);
  switch (info.GetElementType()) {
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_FLOAT:
      ConvertTo32F<float>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_DOUBLE:
      ConvertTo32F<double>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT64:
      ConvertTo32F<int64_t>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT32:
      ConvertTo32F<int32_t>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_INT8:
      ConvertTo32F<int8_t>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_UINT8:
      ConvertTo32F<uint8_t>(value, count, out);
      break;
    case ONNX_TENSOR_ELEMENT_DATA_TYPE_BOOL:
      ConvertTo32F<bool>(value, count, out);
      break;
    default:
      *error = "output '" + name + "' is " + ElementTypeName(info.GetElementType()) +
               ", which the ONNX backends do not read";
      return false;
  }
  return true;
}

class OrtEngine : public OnnxEngine {
 public:
  bool Load(const std::string& path, const DnnOptions& dnn, std::string* error) {
    path_ = path;
    Ort::Env& env = OrtEnv();  // first: ORT logs through it while options are set
    Ort::SessionOptions options;
    if (dnn.target == "cuda_fp16") {
      *error =
          "dnn_target cuda_fp16 is cv::dnn's; with onnxruntime use cuda (an fp16 model "
          "runs in fp16)";
      return false;
    }
    // ORT's pool threads otherwise spin after each run, taking the cores from what runs next
    // (SIFT ran 2x slower after ORT models on 2 cores; docs/benchmarks.md), and on a robot
    // from the VIO.
    options.AddConfigEntry("session.intra_op.allow_spinning", "0");
    if (dnn.target == "cuda") options.AppendExecutionProvider_CUDA(OrtCUDAProviderOptions{});
    session_ = std::make_unique<Ort::Session>(env, path.c_str(), options);
    Ort::AllocatorWithDefaultOptions allocator;
    for (size_t i = 0; i < session_->GetInputCount(); ++i) {
      inputs_.push_back(Describe(session_->GetInputNameAllocated(i, allocator).get(),
                                 session_->GetInputTypeInfo(i)));
    }
    for (size_t i = 0; i < session_->GetOutputCount(); ++i) {
      outputs_.push_back(Describe(session_->GetOutputNameAllocated(i, allocator).get(),
                                  session_->GetOutputTypeInfo(i)));
    }
    return true;
  }

  std::string Name() const override { return DnnEngineVersion("onnxruntime"); }
  bool DeclaredInputs(std::vector<OnnxTensorInfo>* inputs) const override {
    *inputs = inputs_;
    return true;
  }
  bool DeclaredOutputs(std::vector<OnnxTensorInfo>* outputs) const override {
    *outputs = outputs_;
    return true;
  }

  bool Run(const cv::Mat& blob, const std::vector<std::string>& names, std::vector<cv::Mat>* outs,
           std::string* error) const override {
    std::string why;
    if (!CheckInput(blob, &why)) {
      *error = "ONNX model " + path_ + " failed: " + why;
      return false;
    }
    try {
      if (RunSession(blob, names, outs, &why)) return true;
    } catch (const std::exception& e) {
      why = e.what();
    }
    *error = "ONNX model " + path_ + " failed: " + why;
    return false;
  }

 private:
  bool CheckInput(const cv::Mat& blob, std::string* why) const {
    if (inputs_.size() != 1) {
      *why = "it declares " + std::to_string(inputs_.size()) +
             " inputs; the ONNX backends feed one image";
      return false;
    }
    if (inputs_[0].type != "float") {
      *why = "its input '" + inputs_[0].name + "' is " + inputs_[0].type + ", not float";
      return false;
    }
    if (blob.type() != CV_32F || !blob.isContinuous()) {
      *why = "the input blob must be continuous CV_32F";
      return false;
    }
    return true;
  }

  bool RunSession(const cv::Mat& blob, const std::vector<std::string>& names,
                  std::vector<cv::Mat>* outs, std::string* why) const {
    std::vector<int64_t> shape(blob.size.p, blob.size.p + blob.dims);
    const Ort::MemoryInfo memory = Ort::MemoryInfo::CreateCpu(OrtArenaAllocator, OrtMemTypeDefault);
    // ORT does not write its inputs; the C API only lacks a const overload.
    const Ort::Value input = Ort::Value::CreateTensor<float>(
        memory, const_cast<float*>(blob.ptr<float>()), blob.total(), shape.data(), shape.size());
    const char* input_name = inputs_[0].name.c_str();
    std::vector<const char*> output_names;
    for (const std::string& n : names) output_names.push_back(n.c_str());
    // Session::Run is thread-safe (ORT's documented guarantee).
    std::vector<Ort::Value> values = session_->Run(Ort::RunOptions{nullptr}, &input_name, &input, 1,
                                                   output_names.data(), output_names.size());
    outs->assign(values.size(), cv::Mat());
    for (size_t i = 0; i < values.size(); ++i) {
      if (!ToMat(names[i], values[i], &(*outs)[i], why)) return false;
    }
    return true;
  }

  std::string path_;
  std::unique_ptr<Ort::Session> session_;
  std::vector<OnnxTensorInfo> inputs_, outputs_;
};

}  // namespace

std::string OnnxRuntimeLibraryVersion() { return OrtGetApiBase()->GetVersionString(); }

bool CreateOnnxRuntimeEngine(const std::string& model_path, const DnnOptions& options,
                             std::unique_ptr<OnnxEngine>* engine, std::string* error) {
  std::string why;
  auto e = std::make_unique<OrtEngine>();
  try {
    if (InitOrtApi(&why) && e->Load(model_path, options, &why)) {
      *engine = std::move(e);
      return true;
    }
  } catch (const std::exception& ex) {
    why = ex.what();
  }
  *error = "cannot load ONNX model " + model_path + " with onnxruntime: " + why;
  return false;
}

}  // namespace air_hloc
