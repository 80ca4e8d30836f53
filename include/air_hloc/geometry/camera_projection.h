// Templated distortion/projection of the camera models, shared by Camera (double) and the
// Ceres cost functions (Jets) so that refinement and evaluation use the same model.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "air_hloc/geometry/camera.h"

namespace air_hloc {

// Normalised image plane (x, y) -> pixel (u, v) with the model's distortion (COLMAP
// conventions). params must hold CameraModelNumParams(model) values.
template <typename T>
inline void NormalizedToImageT(CameraModel model, const double* params, const T& x, const T& y,
                               T* u, T* v) {
  switch (model) {
    case CameraModel::kSimplePinhole:
      *u = params[0] * x + params[1];
      *v = params[0] * y + params[2];
      return;
    case CameraModel::kPinhole:
      *u = params[0] * x + params[2];
      *v = params[1] * y + params[3];
      return;
    case CameraModel::kSimpleRadial: {
      const T r2 = x * x + y * y;
      const T radial = 1.0 + params[3] * r2;
      *u = params[0] * (radial * x) + params[1];
      *v = params[0] * (radial * y) + params[2];
      return;
    }
    case CameraModel::kRadial: {
      const T r2 = x * x + y * y;
      const T radial = 1.0 + r2 * (params[3] + params[4] * r2);
      *u = params[0] * (radial * x) + params[1];
      *v = params[0] * (radial * y) + params[2];
      return;
    }
    case CameraModel::kOpenCV: {
      const double k1 = params[4], k2 = params[5], p1 = params[6], p2 = params[7];
      const T xx = x * x, yy = y * y, xy = x * y;
      const T r2 = xx + yy;
      const T radial = 1.0 + r2 * (k1 + k2 * r2);
      const T xd = radial * x + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx);
      const T yd = radial * y + 2.0 * p2 * xy + p1 * (r2 + 2.0 * yy);
      *u = params[0] * xd + params[2];
      *v = params[1] * yd + params[3];
      return;
    }
    case CameraModel::kOpenCVFisheye: {
      using std::atan;
      using std::sqrt;
      const double k1 = params[4], k2 = params[5], k3 = params[6], k4 = params[7];
      const T r2 = x * x + y * y;
      T xd = x, yd = y;
      // On the axis theta_d / r -> 1; sqrt has no derivative at 0, so Jets must not reach it.
      if (r2 > T(1e-18)) {
        const T r = sqrt(r2);
        const T theta = atan(r);
        const T t2 = theta * theta;
        const T theta_d = theta * (1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4))));
        const T scale = theta_d / r;
        xd = scale * x;
        yd = scale * y;
      }
      *u = params[0] * xd + params[2];
      *v = params[1] * yd + params[3];
      return;
    }
    case CameraModel::kFullOpenCV: {
      const double k1 = params[4], k2 = params[5], p1 = params[6], p2 = params[7];
      const double k3 = params[8], k4 = params[9], k5 = params[10], k6 = params[11];
      const T xx = x * x, yy = y * y, xy = x * y;
      const T r2 = xx + yy;
      const T radial =
          (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1.0 + r2 * (k4 + r2 * (k5 + r2 * k6)));
      const T xd = radial * x + 2.0 * p1 * xy + p2 * (r2 + 2.0 * xx);
      const T yd = radial * y + 2.0 * p2 * xy + p1 * (r2 + 2.0 * yy);
      *u = params[0] * xd + params[2];
      *v = params[1] * yd + params[3];
      return;
    }
  }
  // Not a valid enumerator: no projection.
  *u = T(std::numeric_limits<double>::quiet_NaN());
  *v = T(std::numeric_limits<double>::quiet_NaN());
}

// Pixel residual (projection minus observation) of a point in camera coordinates, for the
// Ceres cost functors. False for a point at or behind the camera plane, so that the solver
// rejects steps that move it there.
template <typename T>
inline bool ReprojectionResidual(CameraModel model, const double* params,
                                 const Eigen::Matrix<T, 3, 1>& p, const Eigen::Vector2d& pixel,
                                 T* residual) {
  if (!(p.z() > T(1e-12))) return false;
  T u, v;
  NormalizedToImageT(model, params, T(p.x() / p.z()), T(p.y() / p.z()), &u, &v);
  residual[0] = u - pixel.x();
  residual[1] = v - pixel.y();
  return true;
}

}  // namespace air_hloc
