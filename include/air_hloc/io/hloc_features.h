// hloc's feature files (HDF5), read and written with the HDF5 C library:
// - local features, feats-*.h5: one group per image name (its '/' make nested groups), with
//   `keypoints` N x 2 (x, y pixels, pixel centres at integers as air_hloc's), `descriptors`
//   D x N, `scores` N and `image_size` (width, height), any float type (float16 included,
//   as hloc writes with as_half);
// - global features, global-feats-*.h5: per image `global_descriptor`, D (or 1 x D).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>

#include "air_hloc/features/local_features.h"

namespace air_hloc {

struct HlocLocalFeatures {
  KeypointMatrix keypoints;      // N x 2
  DescriptorMatrix descriptors;  // N x D (transposed from the file's D x N)
  Eigen::VectorXf scores;        // N, empty when the file has none
  int width = 0, height = 0;     // image_size, 0 when the file has none
};

// An open feature file. Every failure names the file, the image and the dataset.
class HlocFeatureFile {
 public:
  HlocFeatureFile();
  ~HlocFeatureFile();
  HlocFeatureFile(const HlocFeatureFile&) = delete;
  HlocFeatureFile& operator=(const HlocFeatureFile&) = delete;

  bool Open(const std::string& path, std::string* error);
  const std::string& path() const { return path_; }
  bool HasImage(const std::string& name) const;
  bool ReadLocal(const std::string& name, HlocLocalFeatures* features, std::string* error) const;
  bool ReadGlobal(const std::string& name, Eigen::VectorXf* descriptor, std::string* error) const;

 private:
  bool ReadFloats(const std::string& name, const std::string& dataset, int expected_rank,
                  std::vector<float>* values, std::vector<uint64_t>* dims,
                  std::string* error) const;
  std::string path_;
  int64_t file_ = -1;
};

// Writes a feature file: to a temporary name next to path, renamed into place by Commit().
// Local descriptors are written D x N as hloc does; half = true stores float16 (hloc's
// as_half), else float32.
class HlocFeatureWriter {
 public:
  HlocFeatureWriter();
  ~HlocFeatureWriter();
  HlocFeatureWriter(const HlocFeatureWriter&) = delete;
  HlocFeatureWriter& operator=(const HlocFeatureWriter&) = delete;

  bool Create(const std::string& path, bool half, std::string* error);
  bool WriteLocal(const std::string& name, const HlocLocalFeatures& features, std::string* error);
  bool WriteGlobal(const std::string& name, const Eigen::VectorXf& descriptor, std::string* error);
  bool Commit(std::string* error);

 private:
  bool WriteArray(const std::string& name, const std::string& dataset, const float* data,
                  const std::vector<uint64_t>& dims, bool half, std::string* error);
  int64_t Group(const std::string& name, std::string* error);
  std::string path_, temp_path_;
  bool half_ = false;
  int64_t file_ = -1;
};

}  // namespace air_hloc
