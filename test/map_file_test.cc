#include "air_hloc/map/map_file.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <limits>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/builder.h"
#include "air_hloc/util/file_util.h"
#include "support/map_bytes.h"
#include "support/temp_dir.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

using testing::Crc32;
using testing::FindSection;
using testing::FixChecksum;
using testing::ForgeArrayShape;
using testing::TempDir;

std::string ReadBytes(const std::string& path) {
  std::string bytes;
  std::string error;
  EXPECT_TRUE(ReadFileToString(path, &bytes, &error)) << error;
  return bytes;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

DescriptorMatrix RandomUnitRows(int rows, int cols, std::mt19937* rng) {
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  DescriptorMatrix m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) m(r, c) = uniform(*rng);
    m.row(r).normalize();
  }
  return m;
}

// A small map with every field set to something other than its default.
Map MakeMap(DescriptorPrecision precision) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  Map map;
  map.cameras.push_back(Camera::Pinhole(640, 480, 525, 526, 319.5, 239.5));
  Camera opencv;
  opencv.model = CameraModel::kOpenCV;
  opencv.width = 1024;
  opencv.height = 768;
  opencv.params = {800, 801, 511.5, 383.5, 0.1, -0.05, 0.001, -0.002};
  map.cameras.push_back(opencv);

  constexpr int kDim = 16;
  const int num_points = 7;
  for (int p = 0; p < num_points; ++p) {
    MapPoint point;
    point.xyz = Eigen::Vector3d(p * 0.5, -p * 0.25, 1.0 + p / 3.0);
    point.error = 0.1f * p;
    point.track_length = 2 + p;
    map.points3d.push_back(point);
  }
  const int keypoints[] = {5, 0, 9};
  for (int i = 0; i < 3; ++i) {
    MapImage image;
    image.name =
        "seq-0" + std::to_string(i + 1) + "/frame-00000" + std::to_string(i) + ".color.jpg";
    image.camera_id = i % 2;
    image.cam_from_world = Rigid3d(
        Eigen::Quaterniond(Eigen::AngleAxisd(0.3 + i, Eigen::Vector3d(1, i, 2).normalized())),
        Eigen::Vector3d(i, 2.0 * i, -1.5));
    const int n = keypoints[i];
    image.features.keypoints.resize(n, 2);
    image.features.scales.resize(n);
    for (int k = 0; k < n; ++k) {
      image.features.keypoints(k, 0) = 640 * uniform(rng);
      image.features.keypoints(k, 1) = 480 * uniform(rng);
      image.features.scales(k) = 1 + 10 * uniform(rng);
      image.point3d_ids.push_back(k % 3 == 0 ? kNoPoint3D : (k + i) % num_points);
    }
    image.features.descriptors = RandomUnitRows(n, kDim, &rng);
    if (precision == DescriptorPrecision::kFloat16) {
      // Values the file stores exactly.
      image.features.descriptors = image.features.descriptors.cast<Eigen::half>().cast<float>();
    }
    map.images.push_back(image);
  }

  map.vlad.centers = RandomUnitRows(4, kDim, &rng);
  map.vlad.pca_projection = RandomUnitRows(6, 4 * kDim, &rng);
  map.vlad.pca_mean = Eigen::VectorXf::LinSpaced(4 * kDim, -1, 1);
  map.vlad.power = 0.3;
  map.vlad.max_descriptors = 321;
  map.global_descriptors = RandomUnitRows(3, 6, &rng);
  map.global_model = "vlad";
  map.backends.local = {"sift", "rootsift-test", "a=1\nb=2", "00ff"};
  map.backends.global = {"vlad", "", "c=3", ""};

  map.sift.max_keypoints = 1234;
  map.sift.max_image_size = 777;
  map.sift.contrast_threshold = 0.0123;
  map.sift.edge_threshold = 8.5;
  map.sift.octave_layers = 4;
  map.sift.upsample_first_octave = true;
  map.sift.normalize_contrast = false;
  map.sift.root_sift = false;
  map.sift.descriptor_precision = precision;
  map.calibrated.valid = true;
  map.calibrated.gamma_low = 0.31;
  map.calibrated.gamma_high = 0.57;
  return map;
}

void ExpectMapsEqual(const Map& a, const Map& b, float descriptor_tolerance) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (size_t c = 0; c < a.cameras.size(); ++c) {
    EXPECT_EQ(a.cameras[c].model, b.cameras[c].model);
    EXPECT_EQ(a.cameras[c].width, b.cameras[c].width);
    EXPECT_EQ(a.cameras[c].height, b.cameras[c].height);
    EXPECT_EQ(a.cameras[c].params, b.cameras[c].params);
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    const MapImage& x = a.images[i];
    const MapImage& y = b.images[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.camera_id, y.camera_id);
    EXPECT_EQ(x.cam_from_world.rotation.coeffs(), y.cam_from_world.rotation.coeffs());
    EXPECT_EQ(x.cam_from_world.translation, y.cam_from_world.translation);
    EXPECT_EQ(x.features.keypoints, y.features.keypoints);
    EXPECT_EQ(x.features.scales, y.features.scales);
    ASSERT_EQ(x.features.descriptors.rows(), y.features.descriptors.rows());
    ASSERT_EQ(x.features.descriptors.cols(), y.features.descriptors.cols());
    if (descriptor_tolerance == 0) {
      EXPECT_EQ(x.features.descriptors, y.features.descriptors);
    } else if (x.features.descriptors.size() > 0) {
      EXPECT_LE((x.features.descriptors - y.features.descriptors).cwiseAbs().maxCoeff(),
                descriptor_tolerance);
    }
    EXPECT_EQ(x.point3d_ids, y.point3d_ids);
  }
  ASSERT_EQ(a.points3d.size(), b.points3d.size());
  for (size_t p = 0; p < a.points3d.size(); ++p) {
    EXPECT_EQ(a.points3d[p].xyz, b.points3d[p].xyz);
    EXPECT_EQ(a.points3d[p].error, b.points3d[p].error);
    EXPECT_EQ(a.points3d[p].track_length, b.points3d[p].track_length);
  }
  EXPECT_EQ(a.global_descriptors, b.global_descriptors);
  EXPECT_EQ(a.global_model, b.global_model);
  EXPECT_EQ(a.vlad.centers, b.vlad.centers);
  EXPECT_EQ(a.vlad.pca_mean, b.vlad.pca_mean);
  EXPECT_EQ(a.vlad.pca_projection, b.vlad.pca_projection);
  EXPECT_EQ(a.vlad.power, b.vlad.power);
  EXPECT_EQ(a.vlad.max_descriptors, b.vlad.max_descriptors);
  EXPECT_EQ(a.sift.max_keypoints, b.sift.max_keypoints);
  EXPECT_EQ(a.sift.max_image_size, b.sift.max_image_size);
  EXPECT_EQ(a.sift.contrast_threshold, b.sift.contrast_threshold);
  EXPECT_EQ(a.sift.edge_threshold, b.sift.edge_threshold);
  EXPECT_EQ(a.sift.octave_layers, b.sift.octave_layers);
  EXPECT_EQ(a.sift.upsample_first_octave, b.sift.upsample_first_octave);
  EXPECT_EQ(a.sift.normalize_contrast, b.sift.normalize_contrast);
  EXPECT_EQ(a.sift.root_sift, b.sift.root_sift);
  EXPECT_EQ(a.sift.descriptor_precision, b.sift.descriptor_precision);
  EXPECT_EQ(a.calibrated.valid, b.calibrated.valid);
  EXPECT_EQ(a.calibrated.gamma_low, b.calibrated.gamma_low);
  EXPECT_EQ(a.calibrated.gamma_high, b.calibrated.gamma_high);
  EXPECT_TRUE(a.backends.local == b.backends.local);
  EXPECT_TRUE(a.backends.global == b.backends.global);
}

class MapFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(dir_.path().empty());
    path_ = dir_.path() + "/map.airhloc";
    map_ = MakeMap(DescriptorPrecision::kFloat32);
    std::string error;
    ASSERT_TRUE(map_.Validate(&error)) << error;
    ASSERT_TRUE(WriteMap(path_, map_, &error)) << error;
    bytes_ = ReadBytes(path_);
  }

  // Reads a corrupted copy; must fail cleanly and leave the output untouched.
  std::string ReadCorrupted(const std::string& bytes,
                            const MapLoadOptions& options = MapLoadOptions()) {
    const std::string path = dir_.path() + "/corrupted.airhloc";
    WriteBytes(path, bytes);
    Map map;
    map.global_model = "untouched";
    std::string error;
    EXPECT_FALSE(ReadMap(path, options, &map, &error));
    EXPECT_EQ(map.global_model, "untouched");
    EXPECT_NE(error.find(path), std::string::npos) << error;
    return error;
  }

  TempDir dir_;
  std::string path_;
  Map map_;
  std::string bytes_;
};

TEST_F(MapFileTest, RoundTripFloat32IsExact) {
  Map read;
  std::string error;
  ASSERT_TRUE(ReadMap(path_, &read, &error)) << error;
  ExpectMapsEqual(map_, read, 0);
  EXPECT_EQ(bytes_.substr(0, 8), std::string("AIRHLOC\0", 8));
  uint32_t version = 0;
  std::memcpy(&version, &bytes_[8], 4);
  EXPECT_EQ(version, kMapFileVersion);
  // The checksum is standard CRC-32 over everything before it.
  uint32_t stored;
  std::memcpy(&stored, &bytes_[bytes_.size() - 4], 4);
  EXPECT_EQ(stored, Crc32(bytes_, bytes_.size() - 4));
  // Only the map file in the folder: the temporary file was renamed into place.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir_.path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST_F(MapFileTest, TrustModelRoundTripsAndOlderMapsHaveNone) {
  Map read;
  std::string error;
  ASSERT_TRUE(ReadMap(path_, &read, &error)) << error;
  EXPECT_FALSE(read.trust.valid);  // written without one: no TRST section
  Map with = map_;
  with.trust.valid = true;
  for (int i = 0; i < TrustEvidence::kNumFeatures; ++i) {
    with.trust.mean(i) = 0.5 * i;
    with.trust.scale(i) = 1.0 + i;
    with.trust.weights(i) = -0.25 * i;
  }
  with.trust.bias = 0.75;
  with.trust.min_score = 0.3;
  with.trust.covariance_scale = 7.5;
  with.trust.rotation_floor_rad2 = 1e-6;
  with.trust.position_floor_m2 = 4e-4;
  with.trust.min_verified_view = 0.375;
  const std::string path = dir_.path() + "/trust.airhloc";
  ASSERT_TRUE(WriteMap(path, with, &error)) << error;
  ASSERT_TRUE(ReadMap(path, &read, &error)) << error;
  EXPECT_TRUE(read.trust.valid);
  EXPECT_EQ(read.trust.mean, with.trust.mean);
  EXPECT_EQ(read.trust.scale, with.trust.scale);
  EXPECT_EQ(read.trust.weights, with.trust.weights);
  EXPECT_EQ(read.trust.bias, 0.75);
  EXPECT_EQ(read.trust.min_score, 0.3);
  EXPECT_EQ(read.trust.covariance_scale, 7.5);
  EXPECT_EQ(read.trust.rotation_floor_rad2, 1e-6);
  EXPECT_EQ(read.trust.position_floor_m2, 4e-4);
  EXPECT_EQ(read.trust.min_verified_view, 0.375);
  EXPECT_EQ(read.trust.unusable_num_features, 0);
  EXPECT_EQ(UnusableTrustModelWarning(read.trust), "");
  // A model over another number of features (a map calibrated by another build) is not
  // applied, and says so.
  {
    std::string bytes;
    ASSERT_TRUE(ReadFileToString(path, &bytes, &error)) << error;
    const auto [offset, size] = testing::FindSection(bytes, "TRST");
    ASSERT_GE(size, 5u);
    const int32_t other = TrustEvidence::kNumFeatures - 1;
    std::memcpy(&bytes[offset + 1], &other, sizeof(other));  // after the valid byte
    testing::FixChecksum(&bytes);
    const std::string stale = dir_.path() + "/stale_trust.airhloc";
    ASSERT_TRUE(WriteFileAtomically(stale, bytes, &error)) << error;
    ASSERT_TRUE(ReadMap(stale, &read, &error)) << error;
    EXPECT_FALSE(read.trust.valid);
    EXPECT_EQ(read.trust.unusable_num_features, other);
    const std::string warning = UnusableTrustModelWarning(read.trust);
    EXPECT_NE(warning.find(std::to_string(other) + " features"), std::string::npos) << warning;
    EXPECT_NE(warning.find("air_hloc_calibrate"), std::string::npos) << warning;
  }
  // A model with a bad value is refused with a message naming it.
  with.trust.covariance_scale = -1;
  ASSERT_TRUE(WriteMap(path, with, &error)) << error;
  EXPECT_FALSE(ReadMap(path, &read, &error));
  EXPECT_NE(error.find("covariance scale"), std::string::npos) << error;
}

TEST_F(MapFileTest, RoundTripReducedPrecision) {
  const std::string path = dir_.path() + "/small.airhloc";
  Map half = MakeMap(DescriptorPrecision::kFloat16);
  Map read;
  std::string error;
  ASSERT_TRUE(WriteMap(path, half, &error)) << error;
  ASSERT_TRUE(ReadMap(path, &read, &error)) << error;
  ExpectMapsEqual(half, read, 0);
  const auto half_size = fs::file_size(path);

  Map bytes = MakeMap(DescriptorPrecision::kUint8);
  ASSERT_TRUE(WriteMap(path, bytes, &error)) << error;
  ASSERT_TRUE(ReadMap(path, &read, &error)) << error;
  ExpectMapsEqual(bytes, read, 2.5f / 255);
  for (const MapImage& image : read.images) {
    for (Eigen::Index r = 0; r < image.features.descriptors.rows(); ++r) {
      EXPECT_NEAR(image.features.descriptors.row(r).norm(), 1.0f, 1e-5f);
    }
  }
  EXPECT_LT(fs::file_size(path), half_size);
  EXPECT_LT(half_size, fs::file_size(path_));
}

TEST_F(MapFileTest, DescriptorArrayIs64ByteAligned) {
  // Walk the section table to the descriptor section.
  uint32_t num_sections;
  std::memcpy(&num_sections, &bytes_[12], 4);
  bool found = false;
  for (uint32_t i = 0; i < num_sections; ++i) {
    uint32_t tag;
    uint64_t offset;
    std::memcpy(&tag, &bytes_[24 + 24 * i], 4);
    std::memcpy(&offset, &bytes_[24 + 24 * i + 8], 8);
    EXPECT_EQ(offset % 64, 0u);
    if (std::string(reinterpret_cast<const char*>(&tag), 4) == "DESC") {
      found = true;
      float first;
      std::memcpy(&first, &bytes_[offset + 64], 4);
      EXPECT_EQ(first, map_.images[0].features.descriptors(0, 0));
    }
  }
  EXPECT_TRUE(found);
}

TEST_F(MapFileTest, TruncatedFilesFail) {
  const size_t size = bytes_.size();
  for (size_t length : {size_t{0}, size_t{5}, size_t{8}, size_t{11}, size_t{20}, size_t{30},
                        size_t{100}, size / 2, size - 5, size - 1}) {
    const std::string error = ReadCorrupted(bytes_.substr(0, length));
    EXPECT_TRUE(error.find("truncated") != std::string::npos ||
                error.find("not an air_hloc map") != std::string::npos)
        << length << ": " << error;
  }
}

TEST_F(MapFileTest, FlippedByteFailsChecksum) {
  for (size_t offset : {size_t{40}, size_t{200}, bytes_.size() / 3, bytes_.size() / 2,
                        bytes_.size() - 10, bytes_.size() - 2}) {
    std::string bytes = bytes_;
    bytes[offset] = static_cast<char>(bytes[offset] ^ 0x10);
    const std::string error = ReadCorrupted(bytes);
    EXPECT_NE(error.find("checksum"), std::string::npos) << offset << ": " << error;
  }
}

TEST_F(MapFileTest, WrongVersionAndMagicFail) {
  std::string bytes = bytes_;
  const uint32_t version = 7;
  std::memcpy(&bytes[8], &version, 4);
  std::string error = ReadCorrupted(bytes);
  EXPECT_NE(
      error.find("map version 7 is not supported, expected " + std::to_string(kMinMapFileVersion) +
                 " to " + std::to_string(kMapFileVersion) + ": rebuild the map"),
      std::string::npos)
      << error;
  uint32_t header_version = 0;
  const std::string path = dir_.path() + "/corrupted.airhloc";
  ASSERT_TRUE(ReadMapHeader(path, &header_version, &error)) << error;
  EXPECT_EQ(header_version, 7u);

  bytes = bytes_;
  bytes[0] = 'X';
  error = ReadCorrupted(bytes);
  EXPECT_NE(error.find("not an air_hloc map"), std::string::npos) << error;
  EXPECT_FALSE(ReadMapHeader(path, &header_version, &error));

  error = ReadCorrupted("hello, this is a text file and not a map at all\n");
  EXPECT_NE(error.find("not an air_hloc map"), std::string::npos) << error;
}

// A version-2 map (written before the backends section) loads as SIFT + VLAD; a current
// map without the section is corrupt.
TEST_F(MapFileTest, VersionTwoMapsLoadWithTheDefaultBackends) {
  std::string bytes = bytes_;
  uint32_t num_sections = 0;
  std::memcpy(&num_sections, &bytes[12], 4);
  bool renamed = false;
  for (uint32_t s = 0; s < num_sections; ++s) {
    char* tag = &bytes[24 + 24 * s];
    if (std::memcmp(tag, "BKND", 4) == 0) {
      std::memcpy(tag, "ZZZZ", 4);  // an unknown section, skipped by the reader
      renamed = true;
    }
  }
  ASSERT_TRUE(renamed);
  FixChecksum(&bytes);
  const std::string error = ReadCorrupted(bytes);
  EXPECT_NE(error.find("missing section BKND"), std::string::npos) << error;

  const uint32_t version = 2;
  std::memcpy(&bytes[8], &version, 4);
  FixChecksum(&bytes);
  const std::string path = dir_.path() + "/v2.airhloc";
  WriteBytes(path, bytes);
  Map map;
  std::string read_error;
  ASSERT_TRUE(ReadMap(path, &map, &read_error)) << read_error;
  EXPECT_TRUE(map.backends.local == MapBackends().local);
  EXPECT_TRUE(map.backends.global == MapBackends().global);
  EXPECT_EQ(map.backends.local.kind, "sift");
  EXPECT_EQ(map.backends.global.kind, "vlad");
}

TEST_F(MapFileTest, MissingFileFails) {
  Map map;
  std::string error;
  const std::string path = dir_.path() + "/missing.airhloc";
  EXPECT_FALSE(ReadMap(path, &map, &error));
  EXPECT_NE(error.find(path), std::string::npos) << error;
  uint32_t version;
  EXPECT_FALSE(ReadMapHeader(path, &version, &error));
  EXPECT_FALSE(ReadMap(dir_.path(), &map, &error));  // a folder
}

TEST_F(MapFileTest, CorruptedSizesWithValidChecksumFailWithoutHugeAllocation) {
  // Find the image section and the keypoint array, then write absurd counts into them and
  // recompute the checksum, as a crafted file would.
  uint32_t num_sections;
  std::memcpy(&num_sections, &bytes_[12], 4);
  for (uint32_t i = 0; i < num_sections; ++i) {
    uint32_t tag;
    uint64_t offset, size;
    std::memcpy(&tag, &bytes_[24 + 24 * i], 4);
    std::memcpy(&offset, &bytes_[24 + 24 * i + 8], 8);
    std::memcpy(&size, &bytes_[24 + 24 * i + 16], 8);
    const std::string name(reinterpret_cast<const char*>(&tag), 4);
    for (uint64_t value : {uint64_t{1} << 40, ~uint64_t{0}, uint64_t{1} << 62}) {
      std::string bytes = bytes_;
      if (name == "IMGS" || name == "PTS3") {
        std::memcpy(&bytes[offset], &value, 8);  // element count
      } else if (name == "KPTS" || name == "DESC" || name == "GDSC") {
        std::memcpy(&bytes[offset + 8], &value, 8);  // rows
      } else if (name == "CAMS") {
        const uint32_t count = static_cast<uint32_t>(value >> 33);
        std::memcpy(&bytes[offset], &count, 4);
      } else {
        // Section size in the table.
        std::memcpy(&bytes[24 + 24 * i + 16], &value, 8);
      }
      FixChecksum(&bytes);
      const std::string error = ReadCorrupted(bytes);
      EXPECT_FALSE(error.empty()) << name;
    }
  }
  // A point id out of range passes the checksum but not validation.
  std::string error;
  Map bad = map_;
  bad.images[0].point3d_ids[1] = 99;
  const std::string path = dir_.path() + "/bad.airhloc";
  EXPECT_FALSE(WriteMap(path, bad, &error));
  EXPECT_NE(error.find("3D point 99"), std::string::npos) << error;
  EXPECT_FALSE(fs::exists(path));
}

TEST(MapValidateTest, CatchesInconsistencies) {
  const Map good = MakeMap(DescriptorPrecision::kFloat32);
  std::string error;
  ASSERT_TRUE(good.Validate(&error)) << error;

  Map m = good;
  m.images[2].camera_id = 5;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("camera id 5"), std::string::npos) << error;

  m = good;
  m.images[0].point3d_ids.pop_back();
  EXPECT_FALSE(m.Validate(&error));

  m = good;
  m.images[0].features.descriptors.conservativeResize(Eigen::NoChange, 8);
  EXPECT_FALSE(m.Validate(&error));

  m = good;
  m.global_descriptors.conservativeResize(2, Eigen::NoChange);
  EXPECT_FALSE(m.Validate(&error));

  m = good;
  m.images[1].name = m.images[0].name;
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("twice"), std::string::npos) << error;

  m = good;
  m.images[0].cam_from_world.rotation.coeffs() *= 2;
  EXPECT_FALSE(m.Validate(&error));

  m = good;
  m.points3d[0].xyz.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(m.Validate(&error));
}

TEST(MapValidateTest, CatchesEveryBadIdAndNonFiniteKeypoint) {
  const Map good = MakeMap(DescriptorPrecision::kFloat32);
  const int64_t num_points = static_cast<int64_t>(good.points3d.size());
  std::string error;
  for (int64_t id : {int64_t{-2}, num_points, num_points + 1, std::numeric_limits<int64_t>::min(),
                     std::numeric_limits<int64_t>::max()}) {
    Map m = good;
    m.images[2].point3d_ids[7] = id;
    EXPECT_FALSE(m.Validate(&error)) << id;
    EXPECT_NE(error.find("refers to 3D point " + std::to_string(id)), std::string::npos) << error;
  }
  Map m = good;
  m.images[2].point3d_ids[7] = num_points - 1;  // the last valid id
  m.images[2].point3d_ids[8] = kNoPoint3D;
  EXPECT_TRUE(m.Validate(&error)) << error;
  for (float bad : {std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                    std::numeric_limits<float>::quiet_NaN()}) {
    m = good;
    m.images[2].features.keypoints(8, 1) = bad;
    EXPECT_FALSE(m.Validate(&error)) << bad;
    m = good;
    m.images[0].features.scales(4) = bad;
    EXPECT_FALSE(m.Validate(&error)) << bad;
  }
  m = good;
  m.images[2].features.keypoints(8, 1) = std::numeric_limits<float>::max();  // finite
  m.images[2].features.keypoints(7, 0) = std::numeric_limits<float>::denorm_min();
  EXPECT_TRUE(m.Validate(&error)) << error;
}

// ---------------------------------------------------------------------------------------
// Memory-mapped loading.

MapLoadOptions Mapped(bool verify_checksum) {
  MapLoadOptions options;
  options.memory_map = true;
  options.verify_checksum = verify_checksum;
  return options;
}

// A mapped map's features copied into MapImage, as a full load has them.
Map Materialise(const Map& mapped) {
  Map out = mapped;
  out.mapped_features.reset();
  for (int i = 0; i < mapped.NumImages(); ++i) {
    mapped.CopyFeatures(i, &out.images[i].features);
    const ImageFeatureView view = mapped.Features(i);
    out.images[i].point3d_ids.assign(view.point3d_ids, view.point3d_ids + view.size);
  }
  return out;
}

bool SameBytes(const DescriptorMatrix& a, const DescriptorMatrix& b) {
  // memcmp must not see the null data of an empty matrix.
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(float) * a.size()) == 0);
}

// Whether this process maps path (/proc/self/maps lists mapped files by path, with
// " (deleted)" after it once removed).
bool IsMapped(const std::string& path) {
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    if (line.find(path) != std::string::npos) return true;
  }
  return false;
}

TEST_F(MapFileTest, MappedAccessorsMatchAFullLoadForEveryPrecision) {
  for (DescriptorPrecision precision :
       {DescriptorPrecision::kFloat32, DescriptorPrecision::kFloat16,
        DescriptorPrecision::kUint8}) {
    SCOPED_TRACE(DescriptorPrecisionName(precision));
    const std::string path = dir_.path() + "/" + DescriptorPrecisionName(precision) + ".airhloc";
    std::string error;
    ASSERT_TRUE(WriteMap(path, MakeMap(precision), &error)) << error;
    Map full;
    ASSERT_TRUE(ReadMap(path, &full, &error)) << error;
    EXPECT_FALSE(full.IsMemoryMapped());
    for (bool verify : {true, false}) {
      Map mapped;
      ASSERT_TRUE(ReadMap(path, Mapped(verify), &mapped, &error)) << error;
      ASSERT_TRUE(mapped.IsMemoryMapped());
      ASSERT_EQ(mapped.NumImages(), full.NumImages());
      DescriptorMatrix scratch;
      for (int i = 0; i < mapped.NumImages(); ++i) {
        // Nothing copied into the image records...
        EXPECT_EQ(mapped.images[i].features.size(), 0);
        EXPECT_TRUE(mapped.images[i].point3d_ids.empty());
        // ...and the same bytes through the accessors.
        const ImageFeatureView a = mapped.Features(i);
        const ImageFeatureView b = full.Features(i);
        ASSERT_EQ(a.size, b.size);
        if (a.size > 0) {  // an empty image's views may be null
          EXPECT_EQ(std::memcmp(a.keypoints, b.keypoints, sizeof(float) * 2 * a.size), 0);
          EXPECT_EQ(std::memcmp(a.point3d_ids, b.point3d_ids, sizeof(int64_t) * a.size), 0);
        }
        const DescriptorMatrix& d = mapped.Descriptors(i, &scratch);
        EXPECT_EQ(&d, &scratch);
        EXPECT_TRUE(SameBytes(d, full.Descriptors(i, nullptr))) << "image " << i;
        EXPECT_TRUE(SameBytes(mapped.Descriptors(i, nullptr), full.Descriptors(i, nullptr)));
      }
      ExpectMapsEqual(full, Materialise(mapped), 0);
      EXPECT_TRUE(mapped.Validate(&error)) << error;
    }
  }
}

TEST_F(MapFileTest, MappedLoadWithChecksumRejectsTruncatedAndCorruptedFiles) {
  const size_t size = bytes_.size();
  for (size_t length : {size_t{0}, size_t{11}, size_t{30}, size / 2, size - 1}) {
    const std::string error = ReadCorrupted(bytes_.substr(0, length), Mapped(true));
    EXPECT_TRUE(error.find("truncated") != std::string::npos ||
                error.find("not an air_hloc map") != std::string::npos)
        << length << ": " << error;
  }
  // A flipped byte inside the bulk descriptor section: found by the checksum.
  const auto desc = FindSection(bytes_, "DESC");
  std::string bytes = bytes_;
  bytes[desc.first + 64 + 5] ^= 0x10;
  EXPECT_NE(ReadCorrupted(bytes, Mapped(true)).find("checksum"), std::string::npos);
}

TEST_F(MapFileTest, MappedLoadWithoutChecksumStillChecksStructure) {
  // Truncation changes the size the header declares: found without the checksum.
  const size_t size = bytes_.size();
  for (size_t length : {size_t{5}, size_t{20}, size / 3, size - 4, size - 1}) {
    const std::string error = ReadCorrupted(bytes_.substr(0, length), Mapped(false));
    EXPECT_TRUE(error.find("truncated") != std::string::npos ||
                error.find("not an air_hloc map") != std::string::npos)
        << length << ": " << error;
  }
  // An out-of-range 3D id or a non-finite keypoint is found by validation, before any use.
  const auto ids = FindSection(bytes_, "P3ID");
  std::string bytes = bytes_;
  const int64_t bad_id = 1000;
  std::memcpy(&bytes[ids.first + 64 + 8], &bad_id, 8);
  EXPECT_NE(ReadCorrupted(bytes, Mapped(false)).find("3D point 1000"), std::string::npos);
  const auto kpts = FindSection(bytes_, "KPTS");
  bytes = bytes_;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&bytes[kpts.first + 64 + 4], &nan, 4);
  EXPECT_NE(ReadCorrupted(bytes, Mapped(false)).find("non-finite"), std::string::npos);
  // A damaged section table is still caught.
  bytes = bytes_;
  const uint64_t huge = uint64_t{1} << 40;
  std::memcpy(&bytes[24 + 16], &huge, 8);
  EXPECT_NE(ReadCorrupted(bytes, Mapped(false)).find("outside the file"), std::string::npos);

  // The documented trade-off: a flipped descriptor byte is not detected without the
  // checksum (it changes a descriptor value, nothing else).
  const auto desc = FindSection(bytes_, "DESC");
  bytes = bytes_;
  bytes[desc.first + 64 + 5] ^= 0x10;
  const std::string path = dir_.path() + "/flipped.airhloc";
  WriteBytes(path, bytes);
  Map map;
  std::string error;
  ASSERT_TRUE(ReadMap(path, Mapped(false), &map, &error)) << error;
  DescriptorMatrix scratch;
  EXPECT_FALSE(SameBytes(map.Descriptors(0, &scratch), map_.images[0].features.descriptors));
  EXPECT_FALSE(ReadMap(path, Mapped(true), &map, &error));
}

TEST_F(MapFileTest, WritingAMappedMapRoundTrips) {
  for (DescriptorPrecision precision :
       {DescriptorPrecision::kFloat32, DescriptorPrecision::kFloat16,
        DescriptorPrecision::kUint8}) {
    SCOPED_TRACE(DescriptorPrecisionName(precision));
    const std::string path = dir_.path() + "/source.airhloc";
    const std::string copy = dir_.path() + "/copy.airhloc";
    std::string error;
    ASSERT_TRUE(WriteMap(path, MakeMap(precision), &error)) << error;
    Map mapped;
    ASSERT_TRUE(ReadMap(path, Mapped(true), &mapped, &error)) << error;
    // Same content: the same file, byte for byte (the stored encoding is copied as is).
    ASSERT_TRUE(WriteMap(copy, mapped, &error)) << error;
    EXPECT_EQ(ReadBytes(copy), ReadBytes(path));
    // A changed small section (what calibration does) is written, the features kept.
    mapped.calibrated.gamma_low = 0.11;
    ASSERT_TRUE(WriteMap(copy, mapped, &error)) << error;
    Map read;
    ASSERT_TRUE(ReadMap(copy, &read, &error)) << error;
    EXPECT_EQ(read.calibrated.gamma_low, 0.11);
    ExpectMapsEqual(Materialise(mapped), read, 0);
  }

  // Another storage precision: the mapped descriptors are decoded and re-encoded.
  const std::string path = dir_.path() + "/half.airhloc";
  std::string error;
  ASSERT_TRUE(WriteMap(path, MakeMap(DescriptorPrecision::kFloat16), &error)) << error;
  Map mapped;
  ASSERT_TRUE(ReadMap(path, Mapped(false), &mapped, &error)) << error;
  mapped.sift.descriptor_precision = DescriptorPrecision::kFloat32;
  const std::string wide = dir_.path() + "/wide.airhloc";
  ASSERT_TRUE(WriteMap(wide, mapped, &error)) << error;
  EXPECT_GT(fs::file_size(wide), fs::file_size(path));
  Map read;
  ASSERT_TRUE(ReadMap(wide, &read, &error)) << error;
  ExpectMapsEqual(Materialise(mapped), read, 0);  // float16 values are exact in float32

  // Onto the very file it maps (air_hloc_calibrate --map M writes M): the old file stays
  // mapped and readable, the new one is complete.
  mapped.sift.descriptor_precision = DescriptorPrecision::kFloat16;
  mapped.calibrated.gamma_high = 0.77;
  ASSERT_TRUE(WriteMap(path, mapped, &error)) << error;
  ASSERT_TRUE(ReadMap(path, &read, &error)) << error;
  EXPECT_EQ(read.calibrated.gamma_high, 0.77);
  ExpectMapsEqual(Materialise(mapped), read, 0);
}

TEST_F(MapFileTest, ACopyOfAMappedMapOutlivesTheOriginal) {
  std::string error;
  Map full;
  ASSERT_TRUE(ReadMap(path_, &full, &error)) << error;
  EXPECT_FALSE(IsMapped(path_));  // a full load unmaps the file before returning
  auto original = std::make_unique<Map>();
  ASSERT_TRUE(ReadMap(path_, Mapped(true), original.get(), &error)) << error;
  EXPECT_TRUE(IsMapped(path_));
  Map copy = *original;
  original.reset();
  fs::remove(path_);  // the mapping keeps the data, as for any open file
  EXPECT_TRUE(IsMapped(path_));
  DescriptorMatrix scratch;
  for (int i = 0; i < copy.NumImages(); ++i) {
    EXPECT_TRUE(SameBytes(copy.Descriptors(i, &scratch), full.images[i].features.descriptors));
  }
  ExpectMapsEqual(full, Materialise(copy), 0);
  // The last copy unmaps it.
  copy = Map();
  EXPECT_FALSE(IsMapped(path_));
}

TEST_F(MapFileTest, ValidateChecksMappedLayout) {
  Map mapped;
  std::string error;
  ASSERT_TRUE(ReadMap(path_, Mapped(true), &mapped, &error)) << error;
  ASSERT_TRUE(mapped.Validate(&error)) << error;

  Map m = mapped;
  m.images[0].point3d_ids.push_back(1);  // in-memory features next to mapped ones
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("in-memory features"), std::string::npos) << error;

  m = mapped;
  m.images.pop_back();  // records and row offsets no longer agree
  m.global_descriptors.conservativeResize(2, Eigen::NoChange);
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("row offsets"), std::string::npos) << error;

  auto layout = std::make_shared<MappedFeatures>(*mapped.mapped_features);
  layout->first_row[2] = layout->first_row[1] - 1;  // image 1: -1 rows
  m = mapped;
  m.mapped_features = layout;
  EXPECT_FALSE(m.Validate(&error));

  // A 3D point removed: ids read through the mapping go out of range.
  m = mapped;
  m.points3d.pop_back();
  EXPECT_FALSE(m.Validate(&error));
  EXPECT_NE(error.find("refers to 3D point"), std::string::npos) << error;
  EXPECT_FALSE(WriteMap(dir_.path() + "/bad.airhloc", m, &error));
}

// ---------------------------------------------------------------------------------------
// Crafted files with a valid checksum, and files that are not files.

TEST_F(MapFileTest, ArraysWithRowsButNoColumnsFailInBothModes) {
  // No payload, so nothing bounds the row count; a null data pointer behind it.
  for (const char* name : {"VPMN", "VCEN", "VPPJ", "GDSC", "KPTS", "SCAL", "DESC", "P3ID"}) {
    for (uint64_t rows : {uint64_t{5}, uint64_t{1} << 40, ~uint64_t{0}}) {
      SCOPED_TRACE(std::string(name) + " rows " + std::to_string(rows));
      const std::string bytes = ForgeArrayShape(bytes_, name, rows, 0);
      EXPECT_NE(ReadCorrupted(bytes).find("corrupted map file"), std::string::npos);
      EXPECT_NE(ReadCorrupted(bytes, Mapped(false)).find("corrupted map file"), std::string::npos);
    }
  }
  // An empty array with an absurd column count is no dimension either.
  const std::string bytes = ForgeArrayShape(bytes_, "GDSC", 0, ~uint64_t{0});
  EXPECT_NE(ReadCorrupted(bytes).find("bad shape"), std::string::npos);
}

TEST_F(MapFileTest, AnUnknownElementTypeFailsInEveryMode) {
  // Type 0 once passed as "any descriptor type": sized as 1-byte elements, then decoded as
  // float32, so the accessors read up to 4x past the array (found by map_file_fuzz).
  for (const char* name : {"DESC", "KPTS", "GDSC"}) {
    for (uint32_t dtype : {0u, 5u, 0xffffffffu}) {
      SCOPED_TRACE(std::string(name) + " type " + std::to_string(dtype));
      std::string bytes = bytes_;
      std::memcpy(&bytes[FindSection(bytes_, name).first], &dtype, 4);
      FixChecksum(&bytes);
      MapLoadOptions copied;
      copied.memory_map = false;
      for (const MapLoadOptions& options : {copied, Mapped(true), Mapped(false)}) {
        EXPECT_NE(ReadCorrupted(bytes, options).find("element type " + std::to_string(dtype)),
                  std::string::npos);
      }
    }
  }
}

TEST_F(MapFileTest, NonFiniteRetrievalDataInAFileFails) {
  const float inf = std::numeric_limits<float>::infinity();
  for (const char* name : {"GDSC", "VCEN", "VPMN", "VPPJ"}) {
    SCOPED_TRACE(name);
    std::string bytes = bytes_;
    std::memcpy(&bytes[FindSection(bytes_, name).first + 64 + 4], &inf, 4);
    FixChecksum(&bytes);
    EXPECT_NE(ReadCorrupted(bytes).find("not finite"), std::string::npos);
    EXPECT_NE(ReadCorrupted(bytes, Mapped(true)).find("not finite"), std::string::npos);
  }
  // SIFT options the extractor would reject: max_keypoints is the first field.
  std::string bytes = bytes_;
  const int32_t bad_keypoints = -5;
  std::memcpy(&bytes[FindSection(bytes_, "SIFT").first], &bad_keypoints, 4);
  FixChecksum(&bytes);
  EXPECT_NE(ReadCorrupted(bytes).find("max_keypoints"), std::string::npos);
}

TEST_F(MapFileTest, AFifoFailsWithoutBlocking) {
  const std::string fifo = dir_.path() + "/map.fifo";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0) << std::strerror(errno);
  for (int call = 0; call < 3; ++call) {
    SCOPED_TRACE(call);
    auto result = std::async(std::launch::async, [&] {
      Map map;
      std::string error;
      uint32_t version;
      const bool ok = call == 2 ? ReadMapHeader(fifo, &version, &error)
                                : ReadMap(fifo, Mapped(call == 1), &map, &error);
      return std::make_pair(ok, error);
    });
    if (result.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
      ADD_FAILURE() << "the loader blocks on a FIFO";
      // A writer end releases the blocked open, so that the test ends.
      const int fd = open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
      if (fd >= 0) close(fd);
    }
    const auto [ok, error] = result.get();
    EXPECT_FALSE(ok);
    EXPECT_NE(error.find("not a regular file"), std::string::npos) << error;
    EXPECT_NE(error.find(fifo), std::string::npos) << error;
  }
}

// Limits the address space to what the process uses plus the mapping of a file of
// file_size and a quarter of it again (not enough for a full copy of its bulk, which is also
// larger than the 64 MiB heaps that glibc reserves per thread arena).
bool LimitAddressSpace(uint64_t file_size) {
  long pages = 0;
  std::ifstream("/proc/self/statm") >> pages;
  const rlim_t limit =
      static_cast<rlim_t>(pages) * sysconf(_SC_PAGESIZE) + file_size + file_size / 4;
  const struct rlimit rl = {limit, limit};
  return setrlimit(RLIMIT_AS, &rl) == 0;
}

// Whether that limit stops an allocation of twice the file here. Under an emulator such as
// qemu-user the process's size is the emulator's, so the limit does not bind.
bool AddressSpaceLimitBinds(uint64_t file_size) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (!LimitAddressSpace(file_size)) std::_Exit(3);
    void* p = std::malloc(2 * file_size);
    std::_Exit(p == nullptr ? 0 : 1);
  }
  int status = 0;
  if (pid < 0 || waitpid(pid, &status, 0) != pid) return false;
  return WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

// In a death-test child: loads the map under that limit and exits 0 when the load failed
// with an out-of-memory message.
[[noreturn]] void LoadWithAddressSpaceFor(const std::string& path, uint64_t file_size) {
  if (!LimitAddressSpace(file_size)) std::_Exit(3);
  Map map;
  std::string message;
  const bool ok = ReadMap(path, &map, &message);
  std::fprintf(stderr, "%s\n", message.c_str());
  std::_Exit(ok ? 1 : (message.find("out of memory") != std::string::npos ? 0 : 2));
}

// The loader's memory is bounded by the file, but a full load of a big map can still
// exhaust the address space: a clean error, not an escaping std::bad_alloc.
TEST_F(MapFileTest, OutOfMemoryDuringALoadIsAnError) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reserves the address space that this test limits";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "AddressSanitizer reserves the address space that this test limits";
#endif
#endif
  Map big = map_;
  big.global_model = "external";  // no VLAD dimension check against the codebook
  big.global_descriptors = DescriptorMatrix::Constant(3, 8 << 20, 0.5f);  // 96 MiB
  const std::string path = dir_.path() + "/big.airhloc";
  std::string error;
  ASSERT_TRUE(WriteMap(path, big, &error)) << error;
  big = Map();
  const uint64_t file_size = fs::file_size(path);
  if (!AddressSpaceLimitBinds(file_size)) GTEST_SKIP() << "RLIMIT_AS does not bind here";
  ::testing::FLAGS_gtest_death_test_style = "fast";
  EXPECT_EXIT(LoadWithAddressSpaceFor(path, file_size), ::testing::ExitedWithCode(0),
              "out of memory");
}

TEST(MapValidateTest, NonFiniteRetrievalDataAndBadStoredOptionsFail) {
  const Map good = MakeMap(DescriptorPrecision::kFloat32);
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  struct Case {
    const char* what;
    std::function<void(Map*)> damage;
  };
  const std::vector<Case> cases = {
      {"global descriptors", [&](Map* m) { m->global_descriptors(1, 2) = inf; }},
      {"global descriptors", [&](Map* m) { m->global_descriptors(0, 0) = nan; }},
      {"VLAD codebook", [&](Map* m) { m->vlad.centers(3, 1) = nan; }},
      {"VLAD PCA mean", [&](Map* m) { m->vlad.pca_mean(7) = -inf; }},
      {"VLAD PCA projection", [&](Map* m) { m->vlad.pca_projection(5, 2) = nan; }},
      {"VLAD power", [](Map* m) { m->vlad.power = std::numeric_limits<double>::quiet_NaN(); }},
      {"VLAD power", [](Map* m) { m->vlad.power = 0; }},
      {"max_keypoints", [](Map* m) { m->sift.max_keypoints = 0; }},
      {"contrast_threshold",
       [](Map* m) { m->sift.contrast_threshold = std::numeric_limits<double>::infinity(); }},
      {"octave_layers", [](Map* m) { m->sift.octave_layers = -1; }},
      {"calibrated thresholds",
       [](Map* m) { m->calibrated.gamma_low = std::numeric_limits<double>::quiet_NaN(); }},
      {"calibrated thresholds", [](Map* m) { m->calibrated.gamma_low = 0.9; }},
      {"global descriptors have no dimensions", [](Map* m) { m->global_descriptors.resize(3, 0); }},
  };
  TempDir dir;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    Map m = good;
    c.damage(&m);
    std::string error;
    EXPECT_FALSE(m.Validate(&error));
    EXPECT_NE(error.find(c.what), std::string::npos) << error;
    EXPECT_FALSE(WriteMap(dir.path() + "/bad.airhloc", m, &error));
  }
  // Uncalibrated thresholds are not used, so not checked.
  Map m = good;
  m.calibrated.valid = false;
  m.calibrated.gamma_low = 5;
  std::string error;
  EXPECT_TRUE(m.Validate(&error)) << error;
}

// The pipeline gives the same result on a mapped map as on a full load.
TEST(MappedMapLocaliserTest, SameResultsAsAFullLoad) {
  std::string error;
  PosedImageSet train, queries;
  ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTrain, &train, &error)) << error;
  ASSERT_TRUE(ReadSevenScenes(testing::SmallScene(), Split::kTest, &queries, &error)) << error;
  MapBuilderOptions options;
  options.vlad.num_clusters = 32;
  Map built;
  ASSERT_TRUE(BuildMap(options, train, &built, &error)) << error;
  ASSERT_EQ(built.sift.descriptor_precision, DescriptorPrecision::kFloat16);
  TempDir dir;
  const std::string path = dir.path() + "/scene.airhloc";
  ASSERT_TRUE(WriteMap(path, built, &error)) << error;
  Map full, mapped;
  ASSERT_TRUE(ReadMap(path, &full, &error)) << error;
  ASSERT_TRUE(ReadMap(path, Mapped(false), &mapped, &error)) << error;

  LocaliserOptions localiser_options;
  localiser_options.air.k = 5;
  localiser_options.num_threads = 2;
  const Localiser a(full, localiser_options);
  const Localiser b(mapped, localiser_options);
  int localised = 0;
  for (size_t q = 0; q < queries.images.size(); q += 4) {
    const PosedImage& query = queries.images[q];
    const cv::Mat image = cv::imread(query.image_path);
    ASSERT_FALSE(image.empty()) << query.image_path;
    const Camera& camera = queries.cameras[query.camera_id];
    LocaliseResult ra, rb;
    ASSERT_TRUE(a.Localise(image, camera, &ra)) << ra.message;
    ASSERT_TRUE(b.Localise(image, camera, &rb)) << rb.message;
    EXPECT_EQ(ra.localised(), rb.localised()) << query.name;
    EXPECT_EQ(ra.retrieved, rb.retrieved);
    EXPECT_EQ(ra.pose.num_matches, rb.pose.num_matches);
    EXPECT_EQ(ra.pose.num_correspondences, rb.pose.num_correspondences);
    EXPECT_EQ(ra.pose.num_inliers, rb.pose.num_inliers);
    EXPECT_EQ(ra.pose.cam_from_world.rotation.coeffs(), rb.pose.cam_from_world.rotation.coeffs());
    EXPECT_EQ(ra.pose.cam_from_world.translation, rb.pose.cam_from_world.translation);
    localised += ra.localised();
  }
  EXPECT_GT(localised, 0);  // the comparison covered real poses
}

}  // namespace
}  // namespace air_hloc
