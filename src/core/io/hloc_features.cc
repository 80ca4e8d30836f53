#include "air_hloc/io/hloc_features.h"

#include <hdf5.h>
#include <unistd.h>

#include <cstdio>
#include <vector>

#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

// HDF5 prints its own error stack to stderr by default; failures are reported through
// *error here instead.
void SilenceHdf5() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

// numpy's float16 as HDF5 describes it (sign bit 15, exponent 10..14, mantissa 0..9).
hid_t MakeHalfType() {
  const hid_t type = H5Tcopy(H5T_IEEE_F32LE);
  H5Tset_fields(type, 15, 10, 5, 0, 10);
  H5Tset_size(type, 2);
  H5Tset_ebias(type, 15);
  return type;
}

std::vector<std::string> SplitName(const std::string& name) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (start <= name.size()) {
    size_t end = name.find('/', start);
    if (end == std::string::npos) end = name.size();
    if (end > start) parts.push_back(name.substr(start, end - start));
    start = end + 1;
  }
  return parts;
}

}  // namespace

HlocFeatureFile::HlocFeatureFile() = default;

HlocFeatureFile::~HlocFeatureFile() {
  if (file_ >= 0) H5Fclose(file_);
}

bool HlocFeatureFile::Open(const std::string& path, std::string* error) {
  SilenceHdf5();
  path_ = path;
  if (!FileExists(path)) {
    *error = "feature file " + path + " does not exist";
    return false;
  }
  file_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (file_ < 0) {
    *error = path + " is not an HDF5 file";
    return false;
  }
  return true;
}

bool HlocFeatureFile::HasImage(const std::string& name) const {
  std::string prefix;
  for (const std::string& part : SplitName(name)) {
    prefix += (prefix.empty() ? "" : "/") + part;
    if (H5Lexists(file_, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
  }
  return !prefix.empty();
}

bool HlocFeatureFile::ReadFloats(const std::string& name, const std::string& dataset,
                                 int expected_rank, std::vector<float>* values,
                                 std::vector<uint64_t>* dims, std::string* error) const {
  const std::string what = path_ + ": " + name + "/" + dataset;
  if (!HasImage(name + "/" + dataset)) {
    *error = what + " is missing";
    return false;
  }
  const hid_t set = H5Dopen2(file_, (name + "/" + dataset).c_str(), H5P_DEFAULT);
  if (set < 0) {
    *error = what + " is not a dataset";
    return false;
  }
  const hid_t space = H5Dget_space(set);
  const hid_t type = H5Dget_type(set);
  const H5T_class_t type_class = H5Tget_class(type);
  const int rank = H5Sget_simple_extent_ndims(space);
  bool ok = true;
  if (type_class != H5T_FLOAT && type_class != H5T_INTEGER) {
    *error = what + " is not numeric";
    ok = false;
  } else if (rank != expected_rank) {
    *error = what + " has " + std::to_string(rank) + " dimensions, expected " +
             std::to_string(expected_rank);
    ok = false;
  }
  if (ok) {
    std::vector<hsize_t> d(rank);
    H5Sget_simple_extent_dims(space, d.data(), nullptr);
    dims->assign(d.begin(), d.end());
    hsize_t count = 1;
    for (hsize_t v : d) count *= v;
    values->resize(count);
    if (count > 0 &&
        H5Dread(set, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, values->data()) < 0) {
      *error = what + " cannot be read";
      ok = false;
    }
  }
  H5Tclose(type);
  H5Sclose(space);
  H5Dclose(set);
  return ok;
}

bool HlocFeatureFile::ReadLocal(const std::string& name, HlocLocalFeatures* features,
                                std::string* error) const {
  if (!HasImage(name)) {
    *error = "feature file " + path_ + " has no image " + name;
    return false;
  }
  std::vector<float> kp, desc, scores, size;
  std::vector<uint64_t> kp_dims, desc_dims, score_dims, size_dims;
  if (!ReadFloats(name, "keypoints", 2, &kp, &kp_dims, error) ||
      !ReadFloats(name, "descriptors", 2, &desc, &desc_dims, error)) {
    return false;
  }
  const uint64_t n = kp_dims[0];
  if (kp_dims[1] != 2) {
    *error = path_ + ": " + name + "/keypoints is not N x 2";
    return false;
  }
  if (desc_dims[1] != n) {
    *error = path_ + ": " + name + "/descriptors is " + std::to_string(desc_dims[0]) + " x " +
             std::to_string(desc_dims[1]) + ", expected D x " + std::to_string(n) + " for its " +
             std::to_string(n) + " keypoints";
    return false;
  }
  HlocLocalFeatures result;
  result.keypoints = Eigen::Map<const KeypointMatrix>(kp.data(), n, 2);
  const int dim = static_cast<int>(desc_dims[0]);
  result.descriptors.resize(n, dim);
  for (int d = 0; d < dim; ++d) {
    for (uint64_t k = 0; k < n; ++k) result.descriptors(k, d) = desc[d * n + k];
  }
  if (HasImage(name + "/scores")) {
    if (!ReadFloats(name, "scores", 1, &scores, &score_dims, error)) return false;
    if (score_dims[0] != n) {
      *error = path_ + ": " + name + "/scores has " + std::to_string(score_dims[0]) +
               " entries for " + std::to_string(n) + " keypoints";
      return false;
    }
    result.scores = Eigen::Map<const Eigen::VectorXf>(scores.data(), n);
  }
  if (HasImage(name + "/image_size")) {
    if (!ReadFloats(name, "image_size", 1, &size, &size_dims, error)) return false;
    if (size_dims[0] != 2) {
      *error = path_ + ": " + name + "/image_size is not (width, height)";
      return false;
    }
    result.width = static_cast<int>(size[0]);
    result.height = static_cast<int>(size[1]);
  }
  *features = std::move(result);
  return true;
}

bool HlocFeatureFile::ReadGlobal(const std::string& name, Eigen::VectorXf* descriptor,
                                 std::string* error) const {
  if (!HasImage(name)) {
    *error = "global feature file " + path_ + " has no image " + name;
    return false;
  }
  std::vector<float> values;
  std::vector<uint64_t> dims;
  // hloc writes a vector; some exports keep a leading batch dimension of 1.
  std::string rank1_error;
  if (!ReadFloats(name, "global_descriptor", 1, &values, &dims, &rank1_error)) {
    if (!ReadFloats(name, "global_descriptor", 2, &values, &dims, error)) {
      *error = rank1_error;
      return false;
    }
    if (dims[0] != 1 && dims[1] != 1) {
      *error = path_ + ": " + name + "/global_descriptor is a matrix, not a vector";
      return false;
    }
  }
  *descriptor = Eigen::Map<const Eigen::VectorXf>(values.data(), values.size());
  return true;
}

HlocFeatureWriter::HlocFeatureWriter() = default;

HlocFeatureWriter::~HlocFeatureWriter() {
  if (file_ >= 0) {
    H5Fclose(file_);
    ::unlink(temp_path_.c_str());
  }
}

bool HlocFeatureWriter::Create(const std::string& path, bool half, std::string* error) {
  SilenceHdf5();
  path_ = path;
  temp_path_ = path + ".tmp." + std::to_string(::getpid());
  half_ = half;
  file_ = H5Fcreate(temp_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (file_ < 0) {
    *error = "cannot create " + temp_path_;
    return false;
  }
  return true;
}

int64_t HlocFeatureWriter::Group(const std::string& name, std::string* error) {
  if (H5Lexists(file_, name.c_str(), H5P_DEFAULT) > 0)
    return H5Gopen2(file_, name.c_str(), H5P_DEFAULT);
  const hid_t props = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(props, 1);
  const hid_t group = H5Gcreate2(file_, name.c_str(), props, H5P_DEFAULT, H5P_DEFAULT);
  H5Pclose(props);
  if (group < 0) *error = path_ + ": cannot create group " + name;
  return group;
}

bool HlocFeatureWriter::WriteArray(const std::string& name, const std::string& dataset,
                                   const float* data, const std::vector<uint64_t>& dims, bool half,
                                   std::string* error) {
  const hid_t group = Group(name, error);
  if (group < 0) return false;
  std::vector<hsize_t> d(dims.begin(), dims.end());
  const hid_t space = H5Screate_simple(static_cast<int>(d.size()), d.data(), nullptr);
  const hid_t type = half ? MakeHalfType() : H5Tcopy(H5T_IEEE_F32LE);
  const hid_t set =
      H5Dcreate2(group, dataset.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  bool ok = set >= 0 && H5Dwrite(set, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0;
  if (!ok) *error = path_ + ": cannot write " + name + "/" + dataset;
  if (set >= 0) H5Dclose(set);
  H5Tclose(type);
  H5Sclose(space);
  H5Gclose(group);
  return ok;
}

bool HlocFeatureWriter::WriteLocal(const std::string& name, const HlocLocalFeatures& features,
                                   std::string* error) {
  const uint64_t n = features.keypoints.rows();
  const uint64_t dim = features.descriptors.cols();
  // The file's descriptors are D x N: the transpose of air_hloc's rows.
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> desc_t =
      features.descriptors.transpose();
  const float size[2] = {static_cast<float>(features.width), static_cast<float>(features.height)};
  Eigen::VectorXf scores = features.scores;
  if (scores.size() != static_cast<int64_t>(n)) scores = Eigen::VectorXf::Ones(n);
  return WriteArray(name, "keypoints", features.keypoints.data(), {n, 2}, false, error) &&
         WriteArray(name, "descriptors", desc_t.data(), {dim, n}, half_, error) &&
         WriteArray(name, "scores", scores.data(), {n}, half_, error) &&
         WriteArray(name, "image_size", size, {2}, false, error);
}

bool HlocFeatureWriter::WriteGlobal(const std::string& name, const Eigen::VectorXf& descriptor,
                                    std::string* error) {
  return WriteArray(name, "global_descriptor", descriptor.data(),
                    {static_cast<uint64_t>(descriptor.size())}, half_, error);
}

bool HlocFeatureWriter::Commit(std::string* error) {
  if (file_ < 0) {
    *error = "feature file " + path_ + " was not created";
    return false;
  }
  const bool closed = H5Fclose(file_) >= 0;
  file_ = -1;
  if (!closed || std::rename(temp_path_.c_str(), path_.c_str()) != 0) {
    ::unlink(temp_path_.c_str());
    *error = "cannot write " + path_;
    return false;
  }
  return true;
}

}  // namespace air_hloc
