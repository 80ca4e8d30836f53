#include "air_hloc/features/onnx_features.h"

#include <algorithm>
#include <cmath>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

namespace air_hloc {

cv::Mat OnnxInputBlob(const cv::Mat& image, const OnnxConfig& c) {
  cv::Mat converted;
  const int channels = image.channels();
  if (c.color == "gray") {
    if (channels == 3) {
      cv::cvtColor(image, converted, cv::COLOR_BGR2GRAY);
    } else {
      converted = image;
    }
  } else if (channels == 1) {
    cv::cvtColor(image, converted, cv::COLOR_GRAY2BGR);
  } else {
    converted = image;
  }
  if (c.color == "rgb") cv::cvtColor(converted, converted, cv::COLOR_BGR2RGB);
  cv::Mat resized;
  cv::resize(converted, resized, cv::Size(c.input_width, c.input_height), 0, 0, cv::INTER_AREA);
  cv::Mat value;
  resized.convertTo(value, CV_32F, c.scale);
  std::vector<cv::Mat> planes;
  cv::split(value, planes);
  for (size_t p = 0; p < planes.size(); ++p) {
    const double mean = c.mean.size() == 1 ? c.mean[0] : c.mean[p];
    const double std = c.std.size() == 1 ? c.std[0] : c.std[p];
    planes[p] = (planes[p] - mean) / std;
  }
  cv::merge(planes, value);
  return cv::dnn::blobFromImage(value);  // HWC -> NCHW, no further scaling
}

bool CheckOnnxInputImage(const cv::Mat& image, std::string* error) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    *error = "ONNX backend: expected an 8-bit image with 1 or 3 channels";
    return false;
  }
  return true;
}

cv::Mat CellLogitsToScoreMap(const float* logits, int channels, int cells_h, int cells_w,
                             int cell) {
  cv::Mat scores(cells_h * cell, cells_w * cell, CV_32F);
  const size_t plane = static_cast<size_t>(cells_h) * cells_w;
  for (int cy = 0; cy < cells_h; ++cy) {
    for (int cx = 0; cx < cells_w; ++cx) {
      const size_t at = static_cast<size_t>(cy) * cells_w + cx;
      float top = -INFINITY;
      for (int c = 0; c < channels; ++c) top = std::max(top, logits[c * plane + at]);
      double sum = 0;
      for (int c = 0; c < channels; ++c) sum += std::exp(logits[c * plane + at] - top);
      for (int c = 0; c < cell * cell; ++c) {
        scores.at<float>(cy * cell + c / cell, cx * cell + c % cell) =
            static_cast<float>(std::exp(logits[c * plane + at] - top) / sum);
      }
    }
  }
  return scores;
}

std::vector<ScoredKeypoint> SelectKeypoints(const cv::Mat& scores, int nms_radius, int border,
                                            int max_keypoints, double threshold) {
  std::vector<ScoredKeypoint> out;
  const int h = scores.rows, w = scores.cols;
  for (int y = border; y < h - border; ++y) {
    for (int x = border; x < w - border; ++x) {
      const float s = scores.at<float>(y, x);
      if (s < threshold) continue;
      bool is_max = true;
      for (int dy = -nms_radius; dy <= nms_radius && is_max; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= h) continue;
        for (int dx = -nms_radius; dx <= nms_radius; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= w || (dx == 0 && dy == 0)) continue;
          const float n = scores.at<float>(yy, xx);
          // Ties go to the first in row-major order, so that a plateau keeps one point.
          if (n > s || (n == s && (dy < 0 || (dy == 0 && dx < 0)))) {
            is_max = false;
            break;
          }
        }
      }
      if (is_max) out.push_back({static_cast<float>(x), static_cast<float>(y), s});
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const ScoredKeypoint& a, const ScoredKeypoint& b) {
    return a.score > b.score;
  });
  if (static_cast<int>(out.size()) > max_keypoints) out.resize(max_keypoints);
  return out;
}

DescriptorMatrix SampleDescriptors(const float* map, int dim, int h, int w, int width, int height,
                                   const std::vector<ScoredKeypoint>& keypoints) {
  DescriptorMatrix out(keypoints.size(), dim);
  const size_t plane = static_cast<size_t>(h) * w;
  for (size_t k = 0; k < keypoints.size(); ++k) {
    // Pixel centre -> descriptor-map coordinates, clamped to the map.
    const double u = std::clamp((keypoints[k].x + 0.5) * w / width - 0.5, 0.0, w - 1.0);
    const double v = std::clamp((keypoints[k].y + 0.5) * h / height - 0.5, 0.0, h - 1.0);
    const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
    const int u1 = std::min(u0 + 1, w - 1), v1 = std::min(v0 + 1, h - 1);
    const double fu = u - u0, fv = v - v0;
    for (int d = 0; d < dim; ++d) {
      const float* m = map + d * plane;
      out(k, d) = static_cast<float>((1 - fv) * ((1 - fu) * m[v0 * w + u0] + fu * m[v0 * w + u1]) +
                                     fv * ((1 - fu) * m[v1 * w + u0] + fu * m[v1 * w + u1]));
    }
    const float norm = out.row(k).norm();
    if (norm > 0) out.row(k) /= norm;
  }
  return out;
}

OnnxDenseExtractor::~OnnxDenseExtractor() = default;

bool OnnxDenseExtractor::Create(const std::string& model_path, const OnnxConfig& config,
                                const DnnOptions& dnn, const std::string& name,
                                std::unique_ptr<OnnxDenseExtractor>* extractor,
                                std::string* error) {
  std::unique_ptr<OnnxDenseExtractor> e(new OnnxDenseExtractor);
  e->config_ = config;
  e->name_ = name;
  if (!CreateOnnxEngine(model_path, dnn, &e->net_, error)) return false;
  const cv::Mat blank(config.input_height, config.input_width, CV_8UC3, cv::Scalar::all(128));
  std::vector<cv::Mat> outs;
  if (!e->net_->Run(OnnxInputBlob(blank, config), {config.scores, config.descriptors}, &outs,
                    error))
    return false;
  if (outs.size() != 2 || outs[1].dims != 4 || outs[0].dims != 4) {
    *error = "ONNX model " + model_path + ": expected 4-D outputs '" + config.scores + "' and '" +
             config.descriptors + "'";
    return false;
  }
  const int channels = outs[0].size[1];
  const int cell2 = config.cell * config.cell + 1;
  if (channels != cell2 && channels != 1) {
    *error = "ONNX model " + model_path + ": '" + config.scores + "' has " +
             std::to_string(channels) + " channels; expected " + std::to_string(cell2) +
             " (cell logits with a dustbin) or 1 (a full-resolution score map)";
    return false;
  }
  e->dim_ = outs[1].size[1];
  *extractor = std::move(e);
  return true;
}

bool OnnxDenseExtractor::Extract(const cv::Mat& image, LocalFeatures* features,
                                 std::string* error) const {
  if (!CheckOnnxInputImage(image, error)) return false;
  std::vector<cv::Mat> outs;
  if (!net_->Run(OnnxInputBlob(image, config_), {config_.scores, config_.descriptors}, &outs,
                 error))
    return false;
  const cv::Mat& s = outs[0];
  const cv::Mat& d = outs[1];
  cv::Mat score_map;
  if (s.size[1] == 1) {
    score_map = cv::Mat(s.size[2], s.size[3], CV_32F, const_cast<float*>(s.ptr<float>())).clone();
  } else {
    score_map = CellLogitsToScoreMap(s.ptr<float>(), s.size[1], s.size[2], s.size[3], config_.cell);
  }
  const std::vector<ScoredKeypoint> kps = SelectKeypoints(
      score_map, config_.nms_radius, config_.border, config_.max_keypoints, config_.threshold);
  LocalFeatures out;
  out.descriptors = SampleDescriptors(d.ptr<float>(), d.size[1], d.size[2], d.size[3],
                                      score_map.cols, score_map.rows, kps);
  // Score-map pixels -> original image pixels (pixel centres at integers).
  const double sx = static_cast<double>(image.cols) / score_map.cols;
  const double sy = static_cast<double>(image.rows) / score_map.rows;
  out.keypoints.resize(kps.size(), 2);
  out.scales = Eigen::VectorXf::Constant(kps.size(), static_cast<float>(config_.cell * sx));
  for (size_t k = 0; k < kps.size(); ++k) {
    out.keypoints(k, 0) = static_cast<float>((kps[k].x + 0.5) * sx - 0.5);
    out.keypoints(k, 1) = static_cast<float>((kps[k].y + 0.5) * sy - 0.5);
  }
  *features = std::move(out);
  return true;
}

OnnxGlobalDescriptor::~OnnxGlobalDescriptor() = default;

bool OnnxGlobalDescriptor::Create(const std::string& model_path, const OnnxConfig& config,
                                  const DnnOptions& dnn, const std::string& name,
                                  std::unique_ptr<OnnxGlobalDescriptor>* descriptor,
                                  std::string* error) {
  std::unique_ptr<OnnxGlobalDescriptor> g(new OnnxGlobalDescriptor);
  g->config_ = config;
  g->name_ = name;
  if (!CreateOnnxEngine(model_path, dnn, &g->net_, error)) return false;
  const cv::Mat blank(config.input_height, config.input_width, CV_8UC3, cv::Scalar::all(128));
  std::vector<cv::Mat> outs;
  if (!g->net_->Run(OnnxInputBlob(blank, config), {config.output}, &outs, error)) return false;
  g->dim_ = static_cast<int>(outs[0].total());
  *descriptor = std::move(g);
  return true;
}

bool OnnxGlobalDescriptor::Compute(const cv::Mat& image, const LocalFeatures& features,
                                   Eigen::VectorXf* descriptor, std::string* error) const {
  if (!CheckOnnxInputImage(image, error)) return false;
  std::vector<cv::Mat> outs;
  if (!net_->Run(OnnxInputBlob(image, config_), {config_.output}, &outs, error)) return false;
  const cv::Mat& o = outs[0];
  if (static_cast<int>(o.total()) != dim_) {
    *error = "ONNX global model: output size changed";
    return false;
  }
  Eigen::VectorXf v = Eigen::Map<const Eigen::VectorXf>(o.ptr<float>(), dim_);
  const float norm = v.norm();
  if (!v.allFinite() || !(norm > 0)) {
    *error = "ONNX global model: zero or non-finite descriptor";
    return false;
  }
  *descriptor = v / norm;
  return true;
}

}  // namespace air_hloc
