// Camera models with the parameter order of COLMAP/hloc query lists.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace air_hloc {

enum class CameraModel {
  kSimplePinhole,  // f, cx, cy
  kPinhole,        // fx, fy, cx, cy
  kSimpleRadial,   // f, cx, cy, k
  kRadial,         // f, cx, cy, k1, k2
  kOpenCV,         // fx, fy, cx, cy, k1, k2, p1, p2
  // Equidistant fisheye (ROS "equidistant", OpenCV cv::fisheye): theta_d = theta (1 + k1 theta^2
  // + k2 theta^4 + k3 theta^6 + k4 theta^8) for a ray at angle theta to the optical axis.
  kOpenCVFisheye,  // fx, fy, cx, cy, k1, k2, k3, k4
  // Rational radial and tangential (ROS "plumb_bob" with k3, "rational_polynomial"): radial
  // factor (1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6).
  kFullOpenCV,  // fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
};
// The enumerators' values are COLMAP's model ids (they are stored in map files).
constexpr CameraModel kLastCameraModel = CameraModel::kFullOpenCV;

// Returns false for an unknown name.
bool CameraModelFromName(const std::string& name, CameraModel* model);
std::string CameraModelName(CameraModel model);
// Number of parameters the model takes.
int CameraModelNumParams(CameraModel model);

struct Camera {
  CameraModel model = CameraModel::kPinhole;
  int width = 0;
  int height = 0;
  std::vector<double> params;  // COLMAP order, see CameraModel.

  static Camera Pinhole(int width, int height, double fx, double fy, double cx, double cy);

  double FocalX() const;
  double FocalY() const;
  double PrincipalX() const;
  double PrincipalY() const;
  Eigen::Matrix3d K() const;
  // False only where the model reduces to a pinhole (a fisheye never does).
  bool HasDistortion() const;
  // OpenCV's distortion vector for the model: (k1, k2, p1, p2) for the radial models and
  // OPENCV, (k1, k2, p1, p2, k3, k4, k5, k6) for FULL_OPENCV (cv::projectPoints), and
  // (k1, k2, k3, k4) for OPENCV_FISHEYE (cv::fisheye::projectPoints).
  std::vector<double> OpenCvDistortion() const;
  // Sizes, positive finite focal lengths, finite parameters and their count: false with
  // *why (not null) naming the problem. For input from files and messages.
  bool IsValid(std::string* why) const;
  // The same for programmer errors: throws std::invalid_argument.
  void Check() const;

  // Pixel -> normalised image plane (x/z, y/z), undistorting by Newton's method on the model's
  // projection. NaN where no ray in front of the camera projects to the pixel (outside a
  // fisheye's image circle, where a distortion polynomial folds over).
  Eigen::Vector2d ImageToNormalized(const Eigen::Vector2d& pixel) const;
  // The same for many pixels (the keypoints of a PnP). A fisheye's go through one
  // cv::fisheye::undistortPoints call, as accurate and several times faster
  // (docs/benchmarks.md), each checked by re-projection: the few it misses (it clips beyond
  // 90 degrees) get the solver's answer, NaN included. The other models use the solver per
  // point: cv::undistortPoints' default iterations leave up to 0.77 px on them.
  std::vector<Eigen::Vector2d> ImageToNormalized(const std::vector<Eigen::Vector2d>& pixels) const;
  // Normalised image plane -> pixel, applying distortion.
  Eigen::Vector2d NormalizedToImage(const Eigen::Vector2d& normalized) const;
};

}  // namespace air_hloc
