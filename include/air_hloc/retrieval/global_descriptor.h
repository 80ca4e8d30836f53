// Global (image-level) descriptors for retrieval. Outputs are unit L2 so that cosine
// similarity is a dot product.
#pragma once

#include <string>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "air_hloc/features/local_features.h"

namespace air_hloc {

class GlobalDescriptor {
 public:
  virtual ~GlobalDescriptor() = default;
  // image: the original 8-bit image; features: its local features (VLAD uses them,
  // a learned model may ignore them). Returns false with *error on failure.
  virtual bool Compute(const cv::Mat& image, const LocalFeatures& features,
                       Eigen::VectorXf* descriptor, std::string* error) const = 0;
  virtual int Dim() const = 0;
  virtual std::string Name() const = 0;
};

}  // namespace air_hloc
