// What the node pays per compressed frame when it decodes itself (no image_transport
// plugin): DecodeCompressedImage (cv::imdecode) against the raw path's ImageToMat, side by
// side on one image, as a table (docs/benchmarks.md).
//   air_hloc_decode_bench --image ../shared/datasets/gallery/seq-05/frame-000000.color.jpg
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "air_hloc/ros/msg_conversion.h"

namespace {

// Median and 95th percentile of `repeats` timed calls, in ms.
std::pair<double, double> Time(int repeats, const std::function<void()>& call) {
  std::vector<double> ms;
  for (int i = 0; i < repeats; ++i) {
    const auto start = std::chrono::steady_clock::now();
    call();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                     .count());
  }
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms[std::min(ms.size() - 1, ms.size() * 95 / 100)]};
}

}  // namespace

int main(int argc, char** argv) {
  std::string path;
  int repeats = 200;
  int quality = 90;
  CLI::App app{"Decode cost of compressed camera images against the raw path"};
  app.add_option("--image", path, "an 8-bit colour image (any format OpenCV reads)")->required();
  app.add_option("--repeats", repeats, "timed calls per row")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--jpeg-quality", quality)->check(CLI::Range(1, 100))->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  const cv::Mat mat = cv::imread(path, cv::IMREAD_COLOR);
  if (mat.empty()) {
    fprintf(stderr, "air_hloc_decode_bench: cannot read %s\n", path.c_str());
    return 1;
  }
  const air_hloc::Camera camera =
      air_hloc::Camera::Pinhole(mat.cols, mat.rows, 500, 500, mat.cols / 2.0, mat.rows / 2.0);
  const sensor_msgs::Image raw = air_hloc::MatToImage(mat, "camera_optical");
  printf("%dx%d image, %d repeats per row\n\n", mat.cols, mat.rows, repeats);
  printf("| input | message bytes | to cv::Mat median (ms) | p95 (ms) |\n|---|---|---|---|\n");
  cv::Mat out;
  std::string error;
  const auto raw_t = Time(repeats, [&] { air_hloc::ImageToMat(raw, camera, &out, &error); });
  printf("| raw bgr8 (ImageToMat) | %zu | %.2f | %.2f |\n", raw.data.size(), raw_t.first,
         raw_t.second);
  for (const std::string format : {"jpeg", "png"}) {
    sensor_msgs::CompressedImage compressed;
    if (!air_hloc::EncodeCompressedImage(mat, format, quality, &compressed, &error)) {
      fprintf(stderr, "air_hloc_decode_bench: %s\n", error.c_str());
      return 1;
    }
    sensor_msgs::Image decoded;
    const auto t = Time(repeats, [&] {
      air_hloc::DecodeCompressedImage(compressed, &decoded, &error);
      air_hloc::ImageToMat(decoded, camera, &out, &error);
    });
    printf("| %s%s (decode + ImageToMat) | %zu | %.2f | %.2f |\n", format.c_str(),
           format == "jpeg" ? (" q" + std::to_string(quality)).c_str() : "", compressed.data.size(),
           t.first, t.second);
  }
  return 0;
}
