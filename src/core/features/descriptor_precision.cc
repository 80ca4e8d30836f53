#include <Eigen/Core>

#include "air_hloc/features/sift.h"

namespace air_hloc {

bool DescriptorPrecisionFromName(const std::string& name, DescriptorPrecision* precision) {
  if (name == "float32") {
    *precision = DescriptorPrecision::kFloat32;
  } else if (name == "float16") {
    *precision = DescriptorPrecision::kFloat16;
  } else if (name == "uint8") {
    *precision = DescriptorPrecision::kUint8;
  } else {
    return false;
  }
  return true;
}

std::string DescriptorPrecisionName(DescriptorPrecision precision) {
  switch (precision) {
    case DescriptorPrecision::kFloat32:
      return "float32";
    case DescriptorPrecision::kFloat16:
      return "float16";
    case DescriptorPrecision::kUint8:
      return "uint8";
  }
  return "unknown";
}

void QuantizeDescriptors(DescriptorPrecision precision, DescriptorMatrix* descriptors) {
  switch (precision) {
    case DescriptorPrecision::kFloat32:
      return;
    case DescriptorPrecision::kFloat16:
      *descriptors = descriptors->cast<Eigen::half>().cast<float>();
      return;
    case DescriptorPrecision::kUint8: {
      *descriptors =
          ((*descriptors * 255.0f).array().round().cwiseMax(0.0f).cwiseMin(255.0f) / 255.0f)
              .matrix();
      // Rounding changes the norm slightly; matching assumes unit rows.
      for (Eigen::Index i = 0; i < descriptors->rows(); ++i) {
        const float norm = descriptors->row(i).norm();
        if (norm > 0) descriptors->row(i) /= norm;
      }
      return;
    }
  }
}

}  // namespace air_hloc
