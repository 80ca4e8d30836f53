#include "air_hloc/geometry/camera.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/LU>

#include "air_hloc/geometry/camera_projection.h"

namespace air_hloc {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool IsSimpleModel(CameraModel model) {
  return model == CameraModel::kSimplePinhole || model == CameraModel::kSimpleRadial ||
         model == CameraModel::kRadial;
}

// Distortion coefficients in the common OpenCV form; unused ones are zero.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
};

Distortion GetDistortion(const Camera& camera) {
  Distortion d;
  const std::vector<double>& p = camera.params;
  switch (camera.model) {
    case CameraModel::kSimpleRadial:
      d.k1 = p[3];
      break;
    case CameraModel::kRadial:
      d.k1 = p[3];
      d.k2 = p[4];
      break;
    case CameraModel::kOpenCV:
      d.k1 = p[4];
      d.k2 = p[5];
      d.p1 = p[6];
      d.p2 = p[7];
      break;
    default:
      break;
  }
  return d;
}

// Applies the distortion to (x, y) and returns its Jacobian, for Newton undistortion.
Eigen::Vector2d Distort(const Distortion& d, const Eigen::Vector2d& p, Eigen::Matrix2d* jac) {
  const double x = p.x(), y = p.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d.k1 + d.k2 * r2);
  const double dradial_dr2 = d.k1 + 2.0 * d.k2 * r2;
  const Eigen::Vector2d out(radial * x + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x),
                            radial * y + 2.0 * d.p2 * x * y + d.p1 * (r2 + 2.0 * y * y));
  (*jac)(0, 0) = radial + 2.0 * dradial_dr2 * x * x + 2.0 * d.p1 * y + 6.0 * d.p2 * x;
  (*jac)(0, 1) = 2.0 * dradial_dr2 * x * y + 2.0 * d.p1 * x + 2.0 * d.p2 * y;
  (*jac)(1, 0) = 2.0 * dradial_dr2 * x * y + 2.0 * d.p2 * y + 2.0 * d.p1 * x;
  (*jac)(1, 1) = radial + 2.0 * dradial_dr2 * y * y + 2.0 * d.p2 * x + 6.0 * d.p1 * y;
  return out;
}

bool HasValidParamCount(const Camera& camera) {
  const int n = CameraModelNumParams(camera.model);
  return n > 0 && static_cast<int>(camera.params.size()) == n;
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
      return 8;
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
  const Distortion d = GetDistortion(*this);
  return d.k1 != 0 || d.k2 != 0 || d.p1 != 0 || d.p2 != 0;
}

std::vector<double> Camera::OpenCvDistortion() const {
  if (!HasValidParamCount(*this)) return {0, 0, 0, 0};
  const Distortion d = GetDistortion(*this);
  return {d.k1, d.k2, d.p1, d.p2};
}

void Camera::Check() const {
  const int n = CameraModelNumParams(model);
  if (n < 0) throw std::invalid_argument("Camera: unknown camera model");
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("Camera: width and height must be > 0 (got " +
                                std::to_string(width) + "x" + std::to_string(height) + ")");
  }
  if (static_cast<int>(params.size()) != n) {
    throw std::invalid_argument("Camera: model " + CameraModelName(model) + " takes " +
                                std::to_string(n) + " params, got " +
                                std::to_string(params.size()));
  }
  for (double p : params) {
    if (!std::isfinite(p)) throw std::invalid_argument("Camera: non-finite parameter");
  }
  if (!(FocalX() > 0) || !(FocalY() > 0)) {
    throw std::invalid_argument("Camera: focal lengths must be > 0");
  }
}

Eigen::Vector2d Camera::ImageToNormalized(const Eigen::Vector2d& pixel) const {
  if (!HasValidParamCount(*this)) return Eigen::Vector2d(kNaN, kNaN);
  const Eigen::Vector2d distorted((pixel.x() - PrincipalX()) / FocalX(),
                                  (pixel.y() - PrincipalY()) / FocalY());
  if (!HasDistortion()) return distorted;

  // Newton's method on distort(p) = distorted, starting from the distorted point (exact
  // for zero distortion, close for the mild distortion of real lenses).
  const Distortion d = GetDistortion(*this);
  Eigen::Vector2d p = distorted;
  Eigen::Matrix2d jac;
  for (int it = 0; it < 100; ++it) {
    const Eigen::Vector2d residual = Distort(d, p, &jac) - distorted;
    const double det = jac.determinant();
    if (!(std::abs(det) > 1e-12)) break;  // Distortion folds over here: give up.
    const Eigen::Vector2d step = jac.inverse() * residual;
    p -= step;
    if (!p.allFinite()) return Eigen::Vector2d(kNaN, kNaN);
    if (step.squaredNorm() < 1e-28 * (1.0 + p.squaredNorm())) break;
  }
  return p;
}

Eigen::Vector2d Camera::NormalizedToImage(const Eigen::Vector2d& normalized) const {
  if (!HasValidParamCount(*this)) return Eigen::Vector2d(kNaN, kNaN);
  Eigen::Vector2d pixel;
  NormalizedToImageT(model, params.data(), normalized.x(), normalized.y(), &pixel.x(), &pixel.y());
  return pixel;
}

}  // namespace air_hloc
