// Undistortion and projection of the camera models: the core's solver (Newton's method on
// the one templated projection, see camera_projection.h), the core's batch undistortion (the
// fisheye through OpenCV, checked), and OpenCV's undistortPoints /
// fisheye::undistortPoints and projectPoints / fisheye::projectPoints. Run:
//   air_hloc_camera_bench [--points N] [--repeats R]
// Ground truth: for random pixels over each image, the normalised points the solver finds,
// re-projected with the forward model (which cv::projectPoints reproduces to 1e-9 px,
// see camera_test), so that every method inverts the same exact pixel. Errors are in pixels
// (normalised error times fx); times are per point, best of R runs. Prints a Markdown table.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <random>
#include <string>
#include <vector>

#include "air_hloc/geometry/camera.h"

namespace air_hloc {
namespace {

struct Case {
  std::string label;
  Camera camera;
};

std::vector<Case> Cases() {
  auto make = [](CameraModel model, std::vector<double> params) {
    Camera c;
    c.model = model;
    c.width = 640;
    c.height = 480;
    c.params = std::move(params);
    return c;
  };
  return {
      {"OPENCV (plumb_bob k1 k2 p1 p2)",
       make(CameraModel::kOpenCV, {510, 490, 322, 238, -0.28, 0.07, 0.001, -0.002})},
      {"FULL_OPENCV (rational_polynomial)",
       make(CameraModel::kFullOpenCV,
            {505, 500, 318, 242, 8.53, 3.96, -0.00017, 0.00029, 0.156, 8.89, 6.26, 0.84})},
      {"OPENCV_FISHEYE (equidistant, 160 deg)",
       make(CameraModel::kOpenCVFisheye, {290, 291, 321, 239, -0.01, 0.04, -0.04, 0.008})},
  };
}

double BestUsPerPoint(int repeats, size_t n, const std::function<void()>& run) {
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    const auto start = std::chrono::steady_clock::now();
    run();
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    best = std::min(best, us / n);
  }
  return best;
}

double MaxErrorPx(const std::vector<cv::Point2d>& got, const std::vector<cv::Point2d>& want,
                  double scale) {
  double worst = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    const double e = std::hypot(got[i].x - want[i].x, got[i].y - want[i].y) * scale;
    worst = std::max(worst, std::isfinite(e) ? e : 1e30);
  }
  return worst;
}

void Row(const std::string& model, const std::string& method, double us, double err) {
  std::printf("| %s | %s | %.3f | %.2e |\n", model.c_str(), method.c_str(), us, err);
}

void RunCase(const Case& c, int num_points, int repeats) {
  const Camera& cam = c.camera;
  const bool fisheye = cam.model == CameraModel::kOpenCVFisheye;
  const cv::Matx33d k(cam.FocalX(), 0, cam.PrincipalX(), 0, cam.FocalY(), cam.PrincipalY(), 0, 0,
                      1);
  const std::vector<double> dist = cam.OpenCvDistortion();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(0, cam.width - 1), uy(0, cam.height - 1);
  std::vector<cv::Point2d> pixels, truth;
  std::vector<cv::Point3d> rays;
  while (static_cast<int>(pixels.size()) < num_points) {
    const Eigen::Vector2d n = cam.ImageToNormalized(Eigen::Vector2d(ux(rng), uy(rng)));
    const Eigen::Vector2d p = cam.NormalizedToImage(n);
    pixels.emplace_back(p.x(), p.y());
    truth.emplace_back(n.x(), n.y());
    rays.emplace_back(n.x(), n.y(), 1.0);
  }
  const size_t n = pixels.size();
  const double f = cam.FocalX();
  std::vector<cv::Point2d> out(n);

  // Undistortion.
  double us = BestUsPerPoint(repeats, n, [&] {
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d u = cam.ImageToNormalized(Eigen::Vector2d(pixels[i].x, pixels[i].y));
      out[i] = cv::Point2d(u.x(), u.y());
    }
  });
  Row(c.label, "undistort: ours, ImageToNormalized(pixel) (Newton, per point)", us,
      MaxErrorPx(out, truth, f));
  std::vector<Eigen::Vector2d> eigen_pixels;
  for (const cv::Point2d& p : pixels) eigen_pixels.emplace_back(p.x, p.y);
  us = BestUsPerPoint(repeats, n, [&] {
    const std::vector<Eigen::Vector2d> u = cam.ImageToNormalized(eigen_pixels);
    for (size_t i = 0; i < n; ++i) out[i] = cv::Point2d(u[i].x(), u[i].y());
  });
  Row(c.label, "undistort: ours, ImageToNormalized(pixels) (batch, as PnP calls it)", us,
      MaxErrorPx(out, truth, f));

  if (fisheye) {
    const cv::Vec4d d(dist[0], dist[1], dist[2], dist[3]);
    us = BestUsPerPoint(repeats, n, [&] { cv::fisheye::undistortPoints(pixels, out, k, d); });
    Row(c.label, "undistort: cv::fisheye::undistortPoints (default: 10 it, 1e-8)", us,
        MaxErrorPx(out, truth, f));
    const cv::TermCriteria tight(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-14);
    us = BestUsPerPoint(repeats, n, [&] {
      cv::fisheye::undistortPoints(pixels, out, k, d, cv::noArray(), cv::noArray(), tight);
    });
    Row(c.label, "undistort: cv::fisheye::undistortPoints (100 it, 1e-14)", us,
        MaxErrorPx(out, truth, f));
  } else {
    us = BestUsPerPoint(repeats, n, [&] { cv::undistortPoints(pixels, out, k, dist); });
    Row(c.label, "undistort: cv::undistortPoints (default: 5 it)", us, MaxErrorPx(out, truth, f));
    const cv::TermCriteria tight(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, 1e-10);
    us = BestUsPerPoint(repeats, n, [&] {
      cv::undistortPoints(pixels, out, k, dist, cv::noArray(), cv::noArray(), tight);
    });
    Row(c.label, "undistort: cv::undistortPoints (100 it, 1e-10 px)", us,
        MaxErrorPx(out, truth, f));
  }

  // Projection.
  us = BestUsPerPoint(repeats, n, [&] {
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d p = cam.NormalizedToImage(Eigen::Vector2d(truth[i].x, truth[i].y));
      out[i] = cv::Point2d(p.x(), p.y());
    }
  });
  Row(c.label, "project: ours (per point)", us, MaxErrorPx(out, pixels, 1.0));
  const cv::Vec3d zero(0, 0, 0);
  if (fisheye) {
    const cv::Vec4d d(dist[0], dist[1], dist[2], dist[3]);
    us = BestUsPerPoint(repeats, n,
                        [&] { cv::fisheye::projectPoints(rays, out, zero, zero, k, d); });
    Row(c.label, "project: cv::fisheye::projectPoints (batch)", us, MaxErrorPx(out, pixels, 1.0));
  } else {
    us = BestUsPerPoint(repeats, n, [&] { cv::projectPoints(rays, zero, zero, k, dist, out); });
    Row(c.label, "project: cv::projectPoints (batch)", us, MaxErrorPx(out, pixels, 1.0));
  }
}

}  // namespace
}  // namespace air_hloc

int main(int argc, char** argv) {
  CLI::App app{"Camera model undistortion/projection: the core's against OpenCV's"};
  int num_points = 20000, repeats = 5;
  app.add_option("--points", num_points, "random pixels per model")->capture_default_str();
  app.add_option("--repeats", repeats, "runs per method (best is reported)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::printf("| model | method | us/point | max error (px) |\n|---|---|---|---|\n");
  for (const air_hloc::Case& c : air_hloc::Cases()) air_hloc::RunCase(c, num_points, repeats);
  return 0;
}
