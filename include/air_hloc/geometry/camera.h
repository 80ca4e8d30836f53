// Camera models with the parameter order of COLMAP/hloc query lists.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace air_hloc {

enum class CameraModel {
  kSimplePinhole,  // f, cx, cy
  kPinhole,        // fx, fy, cx, cy
  kSimpleRadial,   // f, cx, cy, k
  kRadial,         // f, cx, cy, k1, k2
  kOpenCV,         // fx, fy, cx, cy, k1, k2, p1, p2
};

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
  bool HasDistortion() const;
  // OpenCV distortion vector (k1, k2, p1, p2), zeros where the model has none.
  std::vector<double> OpenCvDistortion() const;
  // Validates sizes, positive focal lengths and parameter count; throws std::invalid_argument.
  void Check() const;

  // Pixel -> normalised image plane (x/z, y/z), undistorting iteratively.
  Eigen::Vector2d ImageToNormalized(const Eigen::Vector2d& pixel) const;
  // Normalised image plane -> pixel, applying distortion.
  Eigen::Vector2d NormalizedToImage(const Eigen::Vector2d& normalized) const;
};

}  // namespace air_hloc
