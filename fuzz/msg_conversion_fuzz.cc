// sensor_msgs/Image and CameraInfo as they arrive on the wire: deserialised with
// roscpp_serialization from the fuzz bytes, then converted as the node does (camera from
// CameraInfo, encoding check, image to cv::Mat against that camera or, when the
// CameraInfo does not convert, a camera of the image's own size).
//
// Input: uint16 length of the Image message, the Image message, the CameraInfo message.
// Length prefixes inside a message that point past its end are skipped here: roscpp's
// deserialiser resizes before it checks, so they only test the allocator.
#include <ros/serialization.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "air_hloc/ros/msg_conversion.h"
#include "fuzz_util.h"

namespace {

// Walks a serialised message: fixed fields and length-prefixed strings or arrays.
class Walker {
 public:
  Walker(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool Fixed(size_t bytes) { return Take(bytes); }
  bool Prefixed(size_t element_size) {
    uint32_t n;
    if (!Take(4, &n)) return false;
    return static_cast<uint64_t>(n) * element_size <= size_ - pos_ && Take(n * element_size);
  }
  bool Header() { return Fixed(12) && Prefixed(1); }

 private:
  bool Take(size_t bytes, uint32_t* value = nullptr) {
    if (size_ - pos_ < bytes) return false;
    if (value) std::memcpy(value, data_ + pos_, 4);
    pos_ += bytes;
    return true;
  }
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

bool ImageFits(const uint8_t* data, size_t size) {
  Walker w(data, size);
  return w.Header() && w.Fixed(8) && w.Prefixed(1) && w.Fixed(5) && w.Prefixed(1);
}

bool CameraInfoFits(const uint8_t* data, size_t size) {
  Walker w(data, size);
  return w.Header() && w.Fixed(8) && w.Prefixed(1) && w.Prefixed(8) && w.Fixed(8 * 30) &&
         w.Fixed(8 + 17);
}

template <typename Message>
void Deserialise(const uint8_t* data, size_t size, Message* message) {
  ros::serialization::IStream stream(const_cast<uint8_t*>(data), static_cast<uint32_t>(size));
  ros::serialization::deserialize(stream, *message);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace air_hloc;
  if (size < 2) return 0;
  uint16_t image_size;
  std::memcpy(&image_size, data, 2);
  data += 2;
  size -= 2;
  if (image_size > size) image_size = static_cast<uint16_t>(size);
  const uint8_t* info_data = data + image_size;
  const size_t info_size = size - image_size;
  if (!ImageFits(data, image_size) || !CameraInfoFits(info_data, info_size)) return 0;

  sensor_msgs::Image image;
  sensor_msgs::CameraInfo info;
  Deserialise(data, image_size, &image);
  Deserialise(info_data, info_size, &info);

  std::string error;
  Camera camera;
  if (!CameraFromCameraInfo(info, &camera, &error)) {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
    camera = Camera::Pinhole(static_cast<int>(image.width), static_cast<int>(image.height), 500,
                             500, image.width / 2.0, image.height / 2.0);
  }
  error.clear();
  if (!CheckImageEncoding(image.encoding, &error)) AIR_HLOC_FUZZ_CHECK(!error.empty());
  cv::Mat mat;
  error.clear();
  if (ImageToMat(image, camera, &mat, &error)) {
    AIR_HLOC_FUZZ_CHECK(mat.cols == static_cast<int>(image.width));
    AIR_HLOC_FUZZ_CHECK(mat.rows == static_cast<int>(image.height));
    AIR_HLOC_FUZZ_CHECK(mat.depth() == CV_8U && (mat.channels() == 1 || mat.channels() == 3));
  } else {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
  }
  return 0;
}
