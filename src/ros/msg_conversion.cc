#include "air_hloc/ros/msg_conversion.h"

#include <cv_bridge/cv_bridge.h>
#include <sensor_msgs/image_encodings.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "air_hloc/geometry/pose_covariance.h"

namespace air_hloc {
namespace {

// ROS index i (x, y, z, rx, ry, rz) -> core index (rx, ry, rz, cx, cy, cz).
constexpr int kRosToCore[6] = {3, 4, 5, 0, 1, 2};

Eigen::Quaterniond NormalizedOrIdentity(double w, double x, double y, double z) {
  Eigen::Quaterniond q(w, x, y, z);
  const double norm = q.norm();
  if (!(norm > 1e-12) || !std::isfinite(norm)) return Eigen::Quaterniond::Identity();
  q.coeffs() /= norm;
  return q;
}

std::string Size64(uint64_t width, uint64_t height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

}  // namespace

geometry_msgs::Pose ToPoseMsg(const Rigid3d& a_from_b) {
  geometry_msgs::Pose pose;
  pose.position.x = a_from_b.translation.x();
  pose.position.y = a_from_b.translation.y();
  pose.position.z = a_from_b.translation.z();
  const Eigen::Quaterniond q = a_from_b.rotation.normalized();
  pose.orientation.w = q.w();
  pose.orientation.x = q.x();
  pose.orientation.y = q.y();
  pose.orientation.z = q.z();
  return pose;
}

Rigid3d FromPoseMsg(const geometry_msgs::Pose& pose) {
  return Rigid3d(NormalizedOrIdentity(pose.orientation.w, pose.orientation.x, pose.orientation.y,
                                      pose.orientation.z),
                 Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z));
}

geometry_msgs::Transform ToTransformMsg(const Rigid3d& a_from_b) {
  const geometry_msgs::Pose pose = ToPoseMsg(a_from_b);
  geometry_msgs::Transform transform;
  transform.translation.x = pose.position.x;
  transform.translation.y = pose.position.y;
  transform.translation.z = pose.position.z;
  transform.rotation = pose.orientation;
  return transform;
}

Rigid3d FromTransformMsg(const geometry_msgs::Transform& transform) {
  return Rigid3d(
      NormalizedOrIdentity(transform.rotation.w, transform.rotation.x, transform.rotation.y,
                           transform.rotation.z),
      Eigen::Vector3d(transform.translation.x, transform.translation.y, transform.translation.z));
}

RosCovariance CovarianceToRos(const Matrix6d& core_covariance) {
  RosCovariance out;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) out[6 * i + j] = core_covariance(kRosToCore[i], kRosToCore[j]);
  }
  return out;
}

Matrix6d CovarianceFromRos(const RosCovariance& ros_covariance) {
  Matrix6d out;
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) out(kRosToCore[i], kRosToCore[j]) = ros_covariance[6 * i + j];
  }
  return out;
}

geometry_msgs::PoseWithCovariance ToPoseWithCovariance(const Rigid3d& a_from_b,
                                                       const Matrix6d& covariance) {
  geometry_msgs::PoseWithCovariance out;
  out.pose = ToPoseMsg(a_from_b);
  out.covariance = CovarianceToRos(PublishedCovariance(covariance));
  return out;
}

geometry_msgs::PoseWithCovariance ToPoseWithCovariance(const LocaliseResult& result) {
  return ToPoseWithCovariance(result.pose.cam_from_world.Inverse(), result.pose.covariance);
}

namespace {

// Distortion model and coefficients from the CameraInfo's D (ROS orders them as OpenCV
// does) -> the core model and its distortion parameters (after fx, fy, cx, cy). All-zero
// perspective distortion is a plain pinhole; the equidistant projection never is.
bool DistortionFromCameraInfo(const std::string& model, const std::vector<double>& d,
                              CameraModel* core_model, std::vector<double>* params,
                              std::string* error) {
  for (double v : d) {
    if (!std::isfinite(v)) {
      *error = "D has a non-finite coefficient";
      return false;
    }
  }
  // Coefficients the model takes, in ROS order; a longer D may only carry zeros after them.
  size_t count = 0;
  if (model == "plumb_bob") {
    count = 5;  // k1, k2, p1, p2, k3
  } else if (model == "rational_polynomial") {
    count = 8;  // k1, k2, p1, p2, k3, k4, k5, k6
  } else if (model == "equidistant") {
    count = 4;  // k1, k2, k3, k4
  } else if (std::any_of(d.begin(), d.end(), [](double v) { return v != 0; })) {
    *error = "unsupported distortion model '" + model +
             "' (supported: plumb_bob, rational_polynomial, equidistant); feed the rectified "
             "image";
    return false;
  }
  for (size_t i = count; i < d.size(); ++i) {
    if (d[i] != 0) {
      *error = "distortion coefficient D[" + std::to_string(i) + "] = " + std::to_string(d[i]) +
               " is not supported: " + model + " takes " + std::to_string(count) +
               " coefficients (thin-prism and tilt terms are not modelled); feed the rectified "
               "image";
      return false;
    }
  }
  std::vector<double> k(count, 0.0);
  std::copy_n(d.begin(), std::min(count, d.size()), k.begin());
  if (model == "equidistant") {
    if (d.size() < 4) {
      *error = "equidistant D has " + std::to_string(d.size()) + " coefficients, needs 4";
      return false;
    }
    *core_model = CameraModel::kOpenCVFisheye;
    *params = k;
    return true;
  }
  if (std::all_of(k.begin(), k.end(), [](double v) { return v == 0; })) {
    *core_model = CameraModel::kPinhole;
    params->clear();
    return true;
  }
  if (d.size() < 4) {
    *error = "D has " + std::to_string(d.size()) + " coefficients, need 4+";
    return false;
  }
  k.resize(8, 0.0);
  if (k[4] == 0 && k[5] == 0 && k[6] == 0 && k[7] == 0) {
    *core_model = CameraModel::kOpenCV;
    *params = {k[0], k[1], k[2], k[3]};
  } else {
    *core_model = CameraModel::kFullOpenCV;
    *params = k;
  }
  return true;
}

}  // namespace

bool CameraFromCameraInfo(const sensor_msgs::CameraInfo& info, Camera* camera, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = "camera_info (frame '" + info.header.frame_id + "'): " + message;
    return false;
  };
  if (info.width == 0 || info.height == 0) return fail("width or height is zero");
  const double fx = info.K[0], fy = info.K[4], cx = info.K[2], cy = info.K[5];
  if (!(fx > 0 && fy > 0) || !std::isfinite(cx) || !std::isfinite(cy)) {
    return fail("K has no valid focal lengths (uncalibrated camera?)");
  }
  if (info.K[1] != 0) return fail("K has a non-zero skew, which the camera models do not take");

  if (info.width > kMaxImageSide || info.height > kMaxImageSide) {
    return fail("width or height " + Size64(info.width, info.height) + " exceeds " +
                std::to_string(kMaxImageSide));
  }

  // Binning and ROI change the pixel grid; image_geometry's conventions. Distortion acts on
  // the normalised image plane, so it is not affected.
  const double bx = info.binning_x > 1 ? info.binning_x : 1;
  const double by = info.binning_y > 1 ? info.binning_y : 1;
  const bool has_roi = info.roi.width > 0 && info.roi.height > 0;
  if (has_roi && (info.roi.width > kMaxImageSide || info.roi.height > kMaxImageSide)) {
    return fail("roi " + Size64(info.roi.width, info.roi.height) + " exceeds " +
                std::to_string(kMaxImageSide));
  }
  const double x0 = has_roi ? info.roi.x_offset : 0;
  const double y0 = has_roi ? info.roi.y_offset : 0;
  // Both sides are at most kMaxImageSide here, so the casts are defined.
  const int width = static_cast<int>((has_roi ? info.roi.width : info.width) / bx);
  const int height = static_cast<int>((has_roi ? info.roi.height : info.height) / by);
  if (width == 0 || height == 0) {
    return fail(
        "binning " + Size64(info.binning_x, info.binning_y) + " leaves no pixel of " +
        Size64(has_roi ? info.roi.width : info.width, has_roi ? info.roi.height : info.height));
  }

  Camera out;
  std::vector<double> distortion;
  std::string why;
  if (!DistortionFromCameraInfo(info.distortion_model, info.D, &out.model, &distortion, &why)) {
    return fail(why);
  }
  out.width = width;
  out.height = height;
  out.params = {fx / bx, fy / by, (cx - x0) / bx, (cy - y0) / by};
  out.params.insert(out.params.end(), distortion.begin(), distortion.end());
  if (!out.IsValid(&why)) return fail(why);
  *camera = out;
  return true;
}

sensor_msgs::CameraInfo CameraInfoFromCamera(const Camera& camera) {
  sensor_msgs::CameraInfo info;
  info.width = camera.width;
  info.height = camera.height;
  std::vector<double> d = camera.OpenCvDistortion();
  if (camera.model == CameraModel::kOpenCVFisheye) {
    info.distortion_model = "equidistant";
  } else if (d.size() == 8 && (d[5] != 0 || d[6] != 0 || d[7] != 0)) {
    info.distortion_model = "rational_polynomial";
  } else {
    info.distortion_model = "plumb_bob";
    d.resize(5, 0.0);  // k1, k2, p1, p2, k3
  }
  info.D = d;
  const double fx = camera.FocalX(), fy = camera.FocalY();
  const double cx = camera.PrincipalX(), cy = camera.PrincipalY();
  info.K = {fx, 0, cx, 0, fy, cy, 0, 0, 1};
  info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  info.P = {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0};
  return info;
}

bool CheckImageEncoding(const std::string& encoding, std::string* error) {
  namespace enc = sensor_msgs::image_encodings;
  if (encoding == enc::TYPE_8UC1 || encoding == enc::TYPE_8UC3) return true;
  bool known = false;
  try {
    known = (enc::isMono(encoding) || enc::isColor(encoding) || enc::isBayer(encoding)) &&
            enc::bitDepth(encoding) == 8;
  } catch (const std::exception&) {
    known = false;  // bitDepth throws for encodings it does not know
  }
  if (known) return true;
  if (error) {
    *error = "unsupported image encoding '" + encoding +
             "' (need 8-bit mono8, bgr8, rgb8, bgra8, rgba8 or bayer_*8)";
  }
  return false;
}

bool ImageToMat(const sensor_msgs::Image& image, const Camera& camera, cv::Mat* mat,
                std::string* error) {
  namespace enc = sensor_msgs::image_encodings;
  if (!CheckImageEncoding(image.encoding, error)) return false;
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (image.width == 0 || image.height == 0) return fail("empty image (0 pixels)");
  if (image.width > kMaxImageSide || image.height > kMaxImageSide) {
    return fail("image width or height " + Size64(image.width, image.height) + " exceeds " +
                std::to_string(kMaxImageSide));
  }
  if (static_cast<int>(image.width) != camera.width ||
      static_cast<int>(image.height) != camera.height) {
    return fail("image size " + Size64(image.width, image.height) +
                " does not match camera_info's " + Size64(camera.width, camera.height));
  }
  uint64_t channels = 1;
  if (image.encoding == enc::TYPE_8UC3) {
    channels = 3;
  } else if (image.encoding != enc::TYPE_8UC1) {
    channels = enc::numChannels(image.encoding);
  }
  // 64-bit products: 32-bit ones wrap for widths the fields can hold.
  const uint64_t row_bytes = uint64_t{image.width} * channels;
  if (image.step < row_bytes) {
    return fail("image step " + std::to_string(image.step) +
                " is below width x channels = " + std::to_string(row_bytes) + " bytes");
  }
  if (image.step > row_bytes + 4096) {
    // Padding beyond a page per row is no driver's alignment: a corrupt header.
    return fail("image step " + std::to_string(image.step) +
                " is far above width x channels = " + std::to_string(row_bytes) + " bytes");
  }
  const uint64_t needed = uint64_t{image.step} * image.height;
  if (image.data.size() < needed) {
    return fail("image data too short: " + std::to_string(image.data.size()) + " bytes for " +
                Size64(image.width, image.height) + " with step " + std::to_string(image.step) +
                " (need " + std::to_string(needed) + ")");
  }
  try {
    cv_bridge::CvImageConstPtr cv;
    if (image.encoding == enc::TYPE_8UC1 || image.encoding == enc::TYPE_8UC3) {
      cv = cv_bridge::toCvCopy(image);  // generic types: take the bytes as they are
    } else {
      cv = cv_bridge::toCvCopy(image, enc::isMono(image.encoding) ? enc::MONO8 : enc::BGR8);
    }
    *mat = cv->image;
  } catch (const std::exception& e) {
    return fail(std::string("image conversion failed: ") + e.what());
  }
  return true;
}

sensor_msgs::Image MatToImage(const cv::Mat& mat, const std::string& frame_id) {
  std_msgs::Header header;
  header.frame_id = frame_id;
  const std::string encoding = mat.channels() == 1 ? sensor_msgs::image_encodings::MONO8
                                                   : sensor_msgs::image_encodings::BGR8;
  sensor_msgs::Image out;
  cv_bridge::CvImage(header, encoding, mat).toImageMsg(out);
  return out;
}

bool DecodeCompressedImage(const sensor_msgs::CompressedImage& compressed,
                           sensor_msgs::Image* image, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  // compressed_image_transport writes "jpeg", "png" or "<encoding>; jpeg compressed
  // <encoding>"; compressed_depth_image_transport writes "... compressedDepth ...".
  const std::string& format = compressed.format;
  if (format.find("compressedDepth") != std::string::npos) {
    return fail("compressed image format '" + format + "' is a depth image, not a camera image");
  }
  if (!format.empty() && format.find("jpeg") == std::string::npos &&
      format.find("jpg") == std::string::npos && format.find("png") == std::string::npos) {
    return fail("compressed image format '" + format + "' is not JPEG or PNG");
  }
  if (compressed.data.empty()) return fail("compressed image has no data");
  cv::Mat mat;
  try {
    mat = cv::imdecode(compressed.data, cv::IMREAD_UNCHANGED);
  } catch (const std::exception& e) {
    return fail(std::string("compressed image does not decode: ") + e.what());
  }
  if (mat.empty()) {
    return fail("compressed image (" + std::to_string(compressed.data.size()) + " bytes, format '" +
                format + "') does not decode as JPEG or PNG");
  }
  if (mat.depth() != CV_8U) return fail("compressed image is not 8-bit (16-bit PNG?)");
  if (mat.channels() == 4) {
    cv::cvtColor(mat, mat, cv::COLOR_BGRA2BGR);
  } else if (mat.channels() != 1 && mat.channels() != 3) {
    return fail("compressed image has " + std::to_string(mat.channels()) + " channels");
  }
  *image = MatToImage(mat, compressed.header.frame_id);
  image->header = compressed.header;
  return true;
}

bool EncodeCompressedImage(const cv::Mat& mat, const std::string& format, int jpeg_quality,
                           sensor_msgs::CompressedImage* compressed, std::string* error) {
  std::vector<int> params;
  std::string extension;
  if (format == "jpeg") {
    extension = ".jpg";
    params = {cv::IMWRITE_JPEG_QUALITY, jpeg_quality};
  } else if (format == "png") {
    extension = ".png";
  } else {
    if (error) *error = "unknown image compression '" + format + "' (jpeg or png)";
    return false;
  }
  const std::string encoding = mat.channels() == 1 ? "mono8" : "bgr8";
  compressed->format = encoding + "; " + format + " compressed " + encoding;
  try {
    if (!cv::imencode(extension, mat, compressed->data, params)) {
      if (error) *error = "cv::imencode failed for " + format;
      return false;
    }
  } catch (const std::exception& e) {
    if (error) *error = std::string("cv::imencode failed: ") + e.what();
    return false;
  }
  return true;
}

air_hloc::LocalisationResult ToResultMsg(const LocaliseResult& result,
                                         const std_msgs::Header& header, double delay_ms) {
  air_hloc::LocalisationResult msg;
  msg.header = header;
  msg.success = result.localised();
  msg.message = result.message;
  if (result.localised()) {
    msg.pose = ToPoseWithCovariance(result);
    msg.covariance_valid = IsUsableCovariance(result.pose.covariance);
  } else {
    // No pose: a valid quaternion, and the "unknown" covariance rather than zeros, which a
    // consumer could read as a perfect measurement.
    msg.pose.pose.orientation.w = 1;
    msg.pose.covariance = CovarianceToRos(UnknownCovariance());
  }
  msg.score = result.score;
  switch (result.difficulty) {
    case Difficulty::kEasy:
      msg.difficulty = air_hloc::LocalisationResult::DIFFICULTY_EASY;
      break;
    case Difficulty::kMedium:
      msg.difficulty = air_hloc::LocalisationResult::DIFFICULTY_MEDIUM;
      break;
    case Difficulty::kHard:
      msg.difficulty = air_hloc::LocalisationResult::DIFFICULTY_HARD;
      break;
  }
  msg.k = std::max(result.k, 0);
  msg.k_star = std::max(result.k_star, 0);
  msg.pairs_matched = std::max(result.pairs_matched, 0);
  msg.retrieved_ids.assign(result.retrieved.begin(), result.retrieved.end());
  msg.retrieved_similarities.assign(result.retrieved_similarities.begin(),
                                    result.retrieved_similarities.end());
  msg.prior_used = result.prior_used;
  msg.prior_demoted = std::max(result.prior_demoted, 0);
  msg.prior_supported = result.prior_supported;
  msg.prior_mahalanobis2 = result.prior_mahalanobis2;
  msg.matches = std::max(result.pose.num_matches, 0);
  msg.correspondences = std::max(result.pose.num_correspondences, 0);
  msg.inliers = std::max(result.pose.num_inliers, 0);
  msg.runner_up_inliers = std::max(result.pose.runner_up_inliers, 0);
  msg.distinct_support = result.pose.distinct_support;
  msg.confidence = result.pose.confidence;
  msg.t_features_ms = result.times.features_ms;
  msg.t_retrieval_ms = result.times.retrieval_ms;
  msg.t_matching_ms = result.times.matching_ms;
  msg.t_pose_ms = result.times.pose_ms;
  msg.delay_ms = delay_ms;
  return msg;
}

}  // namespace air_hloc
