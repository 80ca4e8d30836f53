#include "air_hloc/features/sift.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace air_hloc {
namespace {

// OpenCV 4.6 always doubles the image with a pixel-corner convention (resize 2x, then
// coordinates halved), which shifts every keypoint by +0.25 px of its input image.
constexpr double kOpenCvUpsampleBias = 0.25;

std::string MatTypeName(const cv::Mat& image) {
  return "depth " + std::to_string(image.depth()) + ", " + std::to_string(image.channels()) +
         " channel(s)";
}

// RootSIFT: L1-normalise then take the square root, giving a unit L2 vector whose dot
// product is the Hellinger kernel on the original histograms.
void NormalizeDescriptors(bool root_sift, DescriptorMatrix* descriptors) {
  for (Eigen::Index i = 0; i < descriptors->rows(); ++i) {
    auto row = descriptors->row(i);
    if (root_sift) {
      row = row.cwiseMax(0.f);
      const float l1 = row.sum();
      if (l1 > 0) row = (row / l1).cwiseSqrt();
    } else {
      const float l2 = row.norm();
      if (l2 > 0) row /= l2;
    }
  }
}

// Global linear stretch of the 1st..99.5th percentile grey levels to 0..255. SIFT's
// contrast threshold is absolute, so this makes it relative to the image's own range:
// dark (night) frames keep their features, without the local texture and noise that
// CLAHE amplifies. The gain is capped so that a black frame stays flat.
void StretchContrast(const cv::Mat& gray, cv::Mat* out) {
  constexpr double kMaxGain = 10.0;
  int histogram[256] = {0};
  for (int y = 0; y < gray.rows; ++y) {
    const uint8_t* row = gray.ptr<uint8_t>(y);
    for (int x = 0; x < gray.cols; ++x) ++histogram[row[x]];
  }
  const int64_t n = int64_t(gray.rows) * gray.cols;
  int64_t below = 0;
  int lo = 0, hi = 255;
  for (int v = 0; v < 256; ++v) {
    below += histogram[v];
    if (below <= n / 100) lo = v + 1;
    if (below < n - n / 200) hi = v + 1;
  }
  hi = std::min(hi, 255);
  if (hi <= lo) {
    *out = gray.clone();
    return;
  }
  const double gain = std::min(255.0 / (hi - lo), kMaxGain);
  cv::Mat lut(1, 256, CV_8U);
  for (int v = 0; v < 256; ++v) lut.at<uint8_t>(v) = cv::saturate_cast<uint8_t>((v - lo) * gain);
  cv::LUT(gray, lut, *out);
}

}  // namespace

void SiftOptions::Check() const {
  if (max_keypoints < 1) throw std::invalid_argument("SiftOptions: max_keypoints must be >= 1");
  if (max_image_size < 16) {
    throw std::invalid_argument("SiftOptions: max_image_size must be >= 16");
  }
  if (!(contrast_threshold >= 0 && contrast_threshold < 1)) {
    throw std::invalid_argument("SiftOptions: contrast_threshold must be in [0, 1)");
  }
  if (!(edge_threshold > 0)) throw std::invalid_argument("SiftOptions: edge_threshold must be > 0");
  if (octave_layers < 1 || octave_layers > 10) {
    throw std::invalid_argument("SiftOptions: octave_layers must be in [1, 10]");
  }
}

SiftExtractor::SiftExtractor(const SiftOptions& options) : options_(options) { options_.Check(); }

bool SiftExtractor::Extract(const cv::Mat& image, LocalFeatures* features,
                            std::string* error) const {
  auto fail = [&](const std::string& message) {
    if (error) *error = "SiftExtractor::Extract: " + message;
    return false;
  };
  if (features == nullptr) return fail("features is null");
  *features = LocalFeatures();
  if (image.empty()) return fail("empty image");
  if (image.depth() != CV_8U) return fail("expected an 8-bit image, got " + MatTypeName(image));
  if (image.dims != 2) return fail("expected a 2-D image");

  cv::Mat gray;
  switch (image.channels()) {
    case 1:
      gray = image;
      break;
    case 3:
      cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
      break;
    case 4:
      cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
      break;
    default:
      return fail("unsupported image type: " + MatTypeName(image));
  }

  // Detection image. Without first-octave upsampling we hand OpenCV (which always doubles
  // its input) a half-size image, so that its doubled first octave lies on the target
  // grid: about the features of an un-upsampled pyramid, at a quarter of the cost.
  const int longer = std::max(gray.cols, gray.rows);
  double target = 1.0;
  if (longer > options_.max_image_size) target = double(options_.max_image_size) / longer;
  if (!options_.upsample_first_octave) target *= 0.5;
  cv::Mat work = gray;
  if (target != 1.0) {
    const int w = std::max(1, int(std::lround(gray.cols * target)));
    const int h = std::max(1, int(std::lround(gray.rows * target)));
    cv::resize(gray, work, cv::Size(w, h), 0, 0, target < 1 ? cv::INTER_AREA : cv::INTER_LINEAR);
  }
  if (options_.normalize_contrast) {
    cv::Mat equalised;
    StretchContrast(work, &equalised);
    work = equalised;
  }
  // Exact per-axis factors from the rounded size; pixel centres at integers in both images.
  const double sx = double(work.cols) / gray.cols;
  const double sy = double(work.rows) / gray.rows;

  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(options_.max_keypoints, options_.octave_layers,
                                            options_.contrast_threshold, options_.edge_threshold);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  try {
    sift->detectAndCompute(work, cv::noArray(), keypoints, descriptors);
  } catch (const cv::Exception& e) {
    return fail(std::string("OpenCV SIFT failed: ") + e.what());
  }

  // OpenCV keeps response ties beyond nfeatures (and every orientation of a point), so
  // cap exactly: strongest first, ties in detection order for determinism.
  std::vector<int> order(keypoints.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return keypoints[a].response > keypoints[b].response; });
  if (int(order.size()) > options_.max_keypoints) order.resize(options_.max_keypoints);

  const int n = int(order.size());
  features->keypoints.resize(n, 2);
  features->scales.resize(n);
  features->descriptors.resize(n, descriptors.empty() ? 128 : descriptors.cols);
  const double size_to_original = 0.5 * (1.0 / sx + 1.0 / sy);
  for (int i = 0; i < n; ++i) {
    const cv::KeyPoint& kp = keypoints[order[i]];
    const double x = kp.pt.x - kOpenCvUpsampleBias;
    const double y = kp.pt.y - kOpenCvUpsampleBias;
    features->keypoints(i, 0) = float((x + 0.5) / sx - 0.5);
    features->keypoints(i, 1) = float((y + 0.5) / sy - 0.5);
    features->scales(i) = float(kp.size * size_to_original);
    const float* src = descriptors.ptr<float>(order[i]);
    std::copy(src, src + descriptors.cols, features->descriptors.row(i).data());
  }
  NormalizeDescriptors(options_.root_sift, &features->descriptors);
  return true;
}

}  // namespace air_hloc
