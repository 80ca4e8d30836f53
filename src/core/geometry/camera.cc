#include "air_hloc/geometry/camera.h"

#include <ceres/jet.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <stdexcept>

#include "air_hloc/geometry/camera_projection.h"

namespace air_hloc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool IsSimpleModel(CameraModel model) {
  return model == CameraModel::kSimplePinhole || model == CameraModel::kSimpleRadial ||
         model == CameraModel::kRadial;
}

using Jet2 = ceres::Jet<double, 2>;

// The model's projection of a normalised point and its Jacobian, by automatic differentiation
// of the one templated projection, so that undistortion inverts exactly what is projected.
Eigen::Vector2d ProjectWithJacobian(const Camera& camera, const Eigen::Vector2d& normalized,
                                    Eigen::Matrix2d* jac) {
  const Jet2 x(normalized.x(), 0), y(normalized.y(), 1);
  Jet2 u, v;
  NormalizedToImageT(camera.model, camera.params.data(), x, y, &u, &v);
  *jac << u.v[0], u.v[1], v.v[0], v.v[1];
  return Eigen::Vector2d(u.a, v.a);
}

// Newton's starting point: the pinhole inverse, for a fisheye the undistorted equidistant
// ray (exact with zero coefficients; the pinhole inverse is far off at wide angles).
Eigen::Vector2d InitialGuess(const Camera& camera, const Eigen::Vector2d& distorted) {
  if (camera.model != CameraModel::kOpenCVFisheye) return distorted;
  const double theta = distorted.norm();
  if (theta < 1e-9) return distorted;
  return distorted * (std::tan(std::min(theta, 1.5)) / theta);
}

bool HasValidParamCount(const Camera& camera) {
  const int n = CameraModelNumParams(camera.model);
  return n > 0 && static_cast<int>(camera.params.size()) == n;
}

// An OpenCV undistortion is taken where it re-projects to its pixel this closely; the
// solver's own answers re-project to about 1e-11 px.
constexpr double kMaxOpenCvResidualPx = 1e-9;

// The fisheye batch through cv::fisheye::undistortPoints, each answer checked by
// re-projection with the model; the solver redoes the ones that miss: OpenCV clips beyond
// 90 degrees and marks solutions that flip across the centre with a far point, where the
// solver finds the NaN of a pixel without a ray.
void UndistortFisheye(const Camera& camera, const std::vector<Eigen::Vector2d>& pixels,
                      std::vector<Eigen::Vector2d>* normalized) {
  static_assert(sizeof(Eigen::Vector2d) == 2 * sizeof(double), "Vector2d is two doubles");
  const int n = static_cast<int>(pixels.size());
  normalized->assign(pixels.size(), Eigen::Vector2d(kNaN, kNaN));
  if (n == 0) return;
  const std::vector<double>& p = camera.params;
  const cv::Matx33d k(p[0], 0, p[2], 0, p[1], p[3], 0, 0, 1);
  const cv::Vec4d d(p[4], p[5], p[6], p[7]);
  // Views of the two arrays: no copies, and OpenCV writes into ours (same size and type).
  const cv::Mat src(n, 1, CV_64FC2, const_cast<double*>(pixels.front().data()));
  cv::Mat dst(n, 1, CV_64FC2, normalized->front().data());
  try {
    cv::fisheye::undistortPoints(src, dst, k, d);
  } catch (const cv::Exception&) {
    normalized->assign(pixels.size(), Eigen::Vector2d(kNaN, kNaN));  // all to the solver
  }
  for (int i = 0; i < n; ++i) {
    Eigen::Vector2d& out = (*normalized)[i];
    const double residual = (camera.NormalizedToImage(out) - pixels[i]).norm();
    if (!(residual <= kMaxOpenCvResidualPx)) out = camera.ImageToNormalized(pixels[i]);
  }
}

}  // namespace

bool CameraModelFromName(const std::string& name, CameraModel* model) {
  if (name == "SIMPLE_PINHOLE") {
    *model = CameraModel::kSimplePinhole;
  } else if (name == "PINHOLE") {
    *model = CameraModel::kPinhole;
  } else if (name == "SIMPLE_RADIAL") {
    *model = CameraModel::kSimpleRadial;
  } else if (name == "RADIAL") {
    *model = CameraModel::kRadial;
  } else if (name == "OPENCV") {
    *model = CameraModel::kOpenCV;
  } else if (name == "OPENCV_FISHEYE") {
    *model = CameraModel::kOpenCVFisheye;
  } else if (name == "FULL_OPENCV") {
    *model = CameraModel::kFullOpenCV;
  } else {
    return false;
  }
  return true;
}

std::string CameraModelName(CameraModel model) {
  switch (model) {
    case CameraModel::kSimplePinhole:
      return "SIMPLE_PINHOLE";
    case CameraModel::kPinhole:
      return "PINHOLE";
    case CameraModel::kSimpleRadial:
      return "SIMPLE_RADIAL";
    case CameraModel::kRadial:
      return "RADIAL";
    case CameraModel::kOpenCV:
      return "OPENCV";
    case CameraModel::kOpenCVFisheye:
      return "OPENCV_FISHEYE";
    case CameraModel::kFullOpenCV:
      return "FULL_OPENCV";
  }
  return "UNKNOWN";
}

int CameraModelNumParams(CameraModel model) {
  switch (model) {
    case CameraModel::kSimplePinhole:
      return 3;
    case CameraModel::kPinhole:
      return 4;
    case CameraModel::kSimpleRadial:
      return 4;
    case CameraModel::kRadial:
      return 5;
    case CameraModel::kOpenCV:
    case CameraModel::kOpenCVFisheye:
      return 8;
    case CameraModel::kFullOpenCV:
      return 12;
  }
  return -1;
}

Camera Camera::Pinhole(int width, int height, double fx, double fy, double cx, double cy) {
  Camera camera;
  camera.model = CameraModel::kPinhole;
  camera.width = width;
  camera.height = height;
  camera.params = {fx, fy, cx, cy};
  return camera;
}

// Accessors return NaN rather than reading out of bounds when params do not match the
// model, so a bad camera propagates as non-finite values instead of crashing.
double Camera::FocalX() const {
  if (!HasValidParamCount(*this)) return kNaN;
  return params[0];
}

double Camera::FocalY() const {
  if (!HasValidParamCount(*this)) return kNaN;
  return IsSimpleModel(model) ? params[0] : params[1];
}

double Camera::PrincipalX() const {
  if (!HasValidParamCount(*this)) return kNaN;
  return IsSimpleModel(model) ? params[1] : params[2];
}

double Camera::PrincipalY() const {
  if (!HasValidParamCount(*this)) return kNaN;
  return IsSimpleModel(model) ? params[2] : params[3];
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d k = Eigen::Matrix3d::Identity();
  k(0, 0) = FocalX();
  k(1, 1) = FocalY();
  k(0, 2) = PrincipalX();
  k(1, 2) = PrincipalY();
  return k;
}

bool Camera::HasDistortion() const {
  if (!HasValidParamCount(*this)) return false;
  switch (model) {
    case CameraModel::kSimplePinhole:
    case CameraModel::kPinhole:
      return false;
    case CameraModel::kOpenCVFisheye:
      return true;  // Equidistant, not perspective, even with zero coefficients.
    case CameraModel::kSimpleRadial:
    case CameraModel::kRadial:
      return std::any_of(params.begin() + 3, params.end(), [](double v) { return v != 0; });
    default:
      return std::any_of(params.begin() + 4, params.end(), [](double v) { return v != 0; });
  }
}

std::vector<double> Camera::OpenCvDistortion() const {
  if (!HasValidParamCount(*this)) return {0, 0, 0, 0};
  const std::vector<double>& p = params;
  switch (model) {
    case CameraModel::kSimpleRadial:
      return {p[3], 0, 0, 0};
    case CameraModel::kRadial:
      return {p[3], p[4], 0, 0};
    case CameraModel::kOpenCV:
    case CameraModel::kOpenCVFisheye:
      return {p[4], p[5], p[6], p[7]};
    case CameraModel::kFullOpenCV:
      return {p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11]};
    default:
      return {0, 0, 0, 0};
  }
}

bool Camera::IsValid(std::string* why) const {
  const int n = CameraModelNumParams(model);
  if (n < 0) {
    *why = "Camera: unknown camera model";
  } else if (width <= 0 || height <= 0) {
    *why = "Camera: width and height must be > 0 (got " + std::to_string(width) + "x" +
           std::to_string(height) + ")";
  } else if (static_cast<int>(params.size()) != n) {
    *why = "Camera: model " + CameraModelName(model) + " takes " + std::to_string(n) +
           " params, got " + std::to_string(params.size());
  } else if (!std::all_of(params.begin(), params.end(),
                          [](double p) { return std::isfinite(p); })) {
    *why = "Camera: non-finite parameter";
  } else if (!(FocalX() > 0) || !(FocalY() > 0)) {
    *why = "Camera: focal lengths must be > 0";
  } else {
    return true;
  }
  return false;
}

void Camera::Check() const {
  std::string why;
  if (!IsValid(&why)) throw std::invalid_argument(why);
}

std::vector<Eigen::Vector2d> Camera::ImageToNormalized(
    const std::vector<Eigen::Vector2d>& pixels) const {
  std::vector<Eigen::Vector2d> normalized;
  if (model == CameraModel::kOpenCVFisheye && HasValidParamCount(*this)) {
    UndistortFisheye(*this, pixels, &normalized);
    return normalized;
  }
  normalized.reserve(pixels.size());
  for (const Eigen::Vector2d& pixel : pixels) normalized.push_back(ImageToNormalized(pixel));
  return normalized;
}

Eigen::Vector2d Camera::ImageToNormalized(const Eigen::Vector2d& pixel) const {
  if (!HasValidParamCount(*this)) return Eigen::Vector2d(kNaN, kNaN);
  const Eigen::Vector2d distorted((pixel.x() - PrincipalX()) / FocalX(),
                                  (pixel.y() - PrincipalY()) / FocalY());
  if (!HasDistortion()) return distorted;

  // Newton's method on project(p) = pixel, halving steps that do not reduce the residual
  // (near a fold or a fisheye's rim a full step can overshoot).
  Eigen::Vector2d p = InitialGuess(*this, distorted);
  Eigen::Matrix2d jac;
  Eigen::Vector2d residual = ProjectWithJacobian(*this, p, &jac) - pixel;
  for (int it = 0; it < 100 && residual.squaredNorm() > 1e-24; ++it) {
    if (!(std::abs(jac.determinant()) > 1e-12)) break;  // Distortion folds over here.
    Eigen::Vector2d step = jac.inverse() * residual;
    Eigen::Matrix2d next_jac;
    Eigen::Vector2d next_residual;
    for (int halving = 0; halving < 20; ++halving, step *= 0.5) {
      next_residual = ProjectWithJacobian(*this, p - step, &next_jac) - pixel;
      if (next_residual.allFinite() && next_residual.squaredNorm() < residual.squaredNorm()) break;
    }
    if (!(next_residual.squaredNorm() < residual.squaredNorm())) break;  // No progress.
    p -= step;
    jac = next_jac;
    residual = next_residual;
  }
  // A pixel that no ray projects to has no undistorted point: NaN rather than a wrong one.
  if (!p.allFinite() || !(residual.norm() < 1e-6 * (1.0 + FocalX())))
    return Eigen::Vector2d(kNaN, kNaN);
  return p;
}

Eigen::Vector2d Camera::NormalizedToImage(const Eigen::Vector2d& normalized) const {
  if (!HasValidParamCount(*this)) return Eigen::Vector2d(kNaN, kNaN);
  Eigen::Vector2d pixel;
  NormalizedToImageT(model, params.data(), normalized.x(), normalized.y(), &pixel.x(), &pixel.y());
  return pixel;
}

}  // namespace air_hloc
