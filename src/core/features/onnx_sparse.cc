#include "air_hloc/features/onnx_sparse.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace air_hloc {
namespace {

std::string ShapeText(const cv::Mat& m) {
  std::string s;
  for (int d = 0; d < m.dims; ++d) s += (d ? " x " : "") + std::to_string(m.size[d]);
  return s.empty() ? "empty" : s;
}

// rows x cols of an output that is rows x cols or 1 x rows x cols; false otherwise.
bool Matrix(const cv::Mat& m, int* rows, int* cols) {
  if (m.dims == 2 || (m.dims == 3 && m.size[0] == 1)) {
    *rows = m.size[m.dims - 2];
    *cols = m.size[m.dims - 1];
    return true;
  }
  return false;
}

// The output as CV_32F values, checked finite.
bool FloatValues(const cv::Mat& m, const std::string& name, cv::Mat* out, std::string* error) {
  if (m.depth() == CV_32F) {
    *out = m.isContinuous() ? m : m.clone();
  } else {
    m.convertTo(*out, CV_32F);
  }
  const float* v = out->ptr<float>();
  for (size_t i = 0; i < out->total(); ++i) {
    if (!std::isfinite(v[i])) {
      *error = "ONNX sparse model: output '" + name + "' has a non-finite value (element " +
               std::to_string(i) + ")";
      return false;
    }
  }
  return true;
}

// The three outputs' shapes against each other: N keypoints, N scores, N descriptors of D.
bool CheckShapes(const OnnxConfig& c, const cv::Mat& keypoints, const cv::Mat& scores,
                 const cv::Mat& descriptors, int* n, int* dim, std::string* error) {
  int two = 0;
  if (!Matrix(keypoints, n, &two) || two != 2) {
    *error = "ONNX sparse model: output '" + c.keypoints + "' is " + ShapeText(keypoints) +
             "; expected N x 2 or 1 x N x 2 keypoints (x, y)";
    return false;
  }
  int non_unit = 0;
  for (int d = 0; d < scores.dims; ++d) non_unit += scores.size[d] != 1;
  if (static_cast<int>(scores.total()) != *n || non_unit > 1) {
    *error = "ONNX sparse model: output '" + c.scores + "' is " + ShapeText(scores) +
             "; expected " + std::to_string(*n) + " scores, one per keypoint";
    return false;
  }
  int rows = 0, cols = 0;
  const bool nd = c.descriptor_layout == "nd";
  const bool fits = Matrix(descriptors, &rows, &cols) && (nd ? rows : cols) == *n;
  *dim = nd ? cols : rows;
  if (!fits || *dim < 1) {
    *error = "ONNX sparse model: output '" + c.descriptors + "' is " + ShapeText(descriptors) +
             "; with descriptor_layout=" + c.descriptor_layout + " expected " +
             (nd ? "N x D or 1 x N x D" : "D x N or 1 x D x N") +
             " with N = " + std::to_string(*n) + " (the keypoints)";
    return false;
  }
  return true;
}

}  // namespace

bool SparseFeaturesFromOutputs(const OnnxConfig& config, const cv::Mat& keypoints,
                               const cv::Mat& scores, const cv::Mat& descriptors, int image_width,
                               int image_height, LocalFeatures* features, std::string* error) {
  int n = 0, dim = 0;
  cv::Mat k, s, d;
  if (!CheckShapes(config, keypoints, scores, descriptors, &n, &dim, error) ||
      !FloatValues(keypoints, config.keypoints, &k, error) ||
      !FloatValues(scores, config.scores, &s, error) ||
      !FloatValues(descriptors, config.descriptors, &d, error)) {
    return false;
  }
  const float* kp = k.ptr<float>();
  const float* score = s.ptr<float>();
  const float* desc = d.ptr<float>();
  std::vector<int> kept;
  for (int i = 0; i < n; ++i) {
    const float x = kp[2 * i], y = kp[2 * i + 1];
    // Pixel centres at integers: the input covers [-0.5, size - 0.5]. Outside it, the model
    // gives some other coordinates (normalised ones, as some exports do).
    if (x < -0.5f || y < -0.5f || x > config.input_width - 0.5f || y > config.input_height - 0.5f) {
      *error = "ONNX sparse model: keypoint " + std::to_string(i) + " (" + std::to_string(x) +
               ", " + std::to_string(y) + ") of '" + config.keypoints + "' is outside the " +
               std::to_string(config.input_width) + " x " + std::to_string(config.input_height) +
               " model input; keypoints must be in input pixels";
      return false;
    }
    if (score[i] >= config.threshold) kept.push_back(i);
  }
  std::stable_sort(kept.begin(), kept.end(), [&](int a, int b) { return score[a] > score[b]; });
  if (static_cast<int>(kept.size()) > config.max_keypoints) kept.resize(config.max_keypoints);

  const double sx = static_cast<double>(image_width) / config.input_width;
  const double sy = static_cast<double>(image_height) / config.input_height;
  const bool nd = config.descriptor_layout == "nd";
  LocalFeatures out;
  out.keypoints.resize(kept.size(), 2);
  out.scales = Eigen::VectorXf::Constant(kept.size(), static_cast<float>(config.cell * sx));
  out.descriptors.resize(kept.size(), dim);
  for (size_t r = 0; r < kept.size(); ++r) {
    const int i = kept[r];
    out.keypoints(r, 0) = static_cast<float>((kp[2 * i] + 0.5) * sx - 0.5);
    out.keypoints(r, 1) = static_cast<float>((kp[2 * i + 1] + 0.5) * sy - 0.5);
    for (int j = 0; j < dim; ++j) {
      out.descriptors(r, j) =
          nd ? desc[static_cast<size_t>(i) * dim + j] : desc[static_cast<size_t>(j) * n + i];
    }
    const float norm = out.descriptors.row(r).norm();
    if (norm > 0) out.descriptors.row(r) /= norm;
  }
  *features = std::move(out);
  return true;
}

OnnxSparseExtractor::~OnnxSparseExtractor() = default;

bool OnnxSparseExtractor::Create(const std::string& model_path, const OnnxConfig& config,
                                 const DnnOptions& dnn, const std::string& name,
                                 std::unique_ptr<OnnxSparseExtractor>* extractor,
                                 std::string* error) {
  std::unique_ptr<OnnxSparseExtractor> e(new OnnxSparseExtractor);
  e->config_ = config;
  e->name_ = name;
  if (!CreateOnnxEngine(model_path, dnn, &e->net_, error)) return false;
  const cv::Mat blank(config.input_height, config.input_width, CV_8UC3, cv::Scalar::all(128));
  std::vector<cv::Mat> outs;
  int n = 0;
  if (!e->net_->Run(OnnxInputBlob(blank, config),
                    {config.keypoints, config.scores, config.descriptors}, &outs, error)) {
    return false;
  }
  if (!CheckShapes(config, outs[0], outs[1], outs[2], &n, &e->dim_, error)) {
    *error = model_path + ": " + *error;
    return false;
  }
  *extractor = std::move(e);
  return true;
}

bool OnnxSparseExtractor::Extract(const cv::Mat& image, LocalFeatures* features,
                                  std::string* error) const {
  if (!CheckOnnxInputImage(image, error)) return false;
  std::vector<cv::Mat> outs;
  LocalFeatures out;
  if (!net_->Run(OnnxInputBlob(image, config_),
                 {config_.keypoints, config_.scores, config_.descriptors}, &outs, error) ||
      !SparseFeaturesFromOutputs(config_, outs[0], outs[1], outs[2], image.cols, image.rows, &out,
                                 error)) {
    return false;
  }
  if (out.descriptors.cols() != dim_) {
    *error = "ONNX sparse model: the descriptor dimension changed from " + std::to_string(dim_) +
             " to " + std::to_string(out.descriptors.cols());
    return false;
  }
  *features = std::move(out);
  return true;
}

}  // namespace air_hloc
