// The map loader on arbitrary bytes, in both modes. The first byte picks the options; the
// rest is the file. With the checksum verified the harness fixes the CRC up, so that the
// structural checks behind it are reached. After a successful load every accessor runs,
// and the map must survive a write and a re-read unchanged.
#include <zlib.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "air_hloc/map/map_file.h"
#include "fuzz_util.h"

namespace air_hloc {
namespace {

void TouchEverything(const Map& map) {
  DescriptorMatrix scratch;
  LocalFeatures copy;
  double sum = 0;
  for (int i = 0; i < map.NumImages(); ++i) {
    const ImageFeatureView view = map.Features(i);
    for (int k = 0; k < view.size; ++k) {
      sum += view.Keypoint(k).sum();
      const int64_t id = view.point3d_ids[k];
      AIR_HLOC_FUZZ_CHECK(id == kNoPoint3D ||
                          (id >= 0 && id < static_cast<int64_t>(map.points3d.size())));
      if (id != kNoPoint3D) sum += map.points3d[id].xyz.sum();
    }
    const DescriptorMatrix& d = map.Descriptors(i, &scratch);
    AIR_HLOC_FUZZ_CHECK(d.rows() == view.size);
    if (d.size() > 0) sum += d.sum();
    map.CopyFeatures(i, &copy);
    AIR_HLOC_FUZZ_CHECK(copy.size() == view.size);
    AIR_HLOC_FUZZ_CHECK(map.images[i].camera_id >= 0 &&
                        map.images[i].camera_id < static_cast<int>(map.cameras.size()));
  }
  std::string error;
  AIR_HLOC_FUZZ_CHECK(map.Validate(&error));
  // Keeps the reads from being optimised away.
  if (sum == 12345.678) fprintf(stderr, "%f\n", sum);
}

void ExpectSameMap(const Map& a, const Map& b) {
  AIR_HLOC_FUZZ_CHECK(a.NumImages() == b.NumImages());
  AIR_HLOC_FUZZ_CHECK(a.cameras.size() == b.cameras.size());
  AIR_HLOC_FUZZ_CHECK(a.points3d.size() == b.points3d.size());
  AIR_HLOC_FUZZ_CHECK(a.global_model == b.global_model);
  AIR_HLOC_FUZZ_CHECK(a.global_descriptors.rows() == b.global_descriptors.rows() &&
                      a.global_descriptors.cols() == b.global_descriptors.cols());
  AIR_HLOC_FUZZ_CHECK(a.vlad.centers.size() == b.vlad.centers.size());
  for (int i = 0; i < a.NumImages(); ++i) {
    AIR_HLOC_FUZZ_CHECK(a.images[i].name == b.images[i].name);
    const ImageFeatureView x = a.Features(i), y = b.Features(i);
    AIR_HLOC_FUZZ_CHECK(x.size == y.size);
    AIR_HLOC_FUZZ_CHECK(x.size == 0 ||
                        std::memcmp(x.point3d_ids, y.point3d_ids, sizeof(int64_t) * x.size) == 0);
  }
}

}  // namespace
}  // namespace air_hloc

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace air_hloc;
  if (size < 1) return 0;
  MapLoadOptions options;
  options.memory_map = (data[0] & 1) != 0;
  options.verify_checksum = (data[0] & 2) != 0;
  std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  if (options.verify_checksum && bytes.size() >= 4) {
    const uint32_t crc = static_cast<uint32_t>(crc32_z(
        crc32_z(0, nullptr, 0), reinterpret_cast<const Bytef*>(bytes.data()), bytes.size() - 4));
    std::memcpy(&bytes[bytes.size() - 4], &crc, 4);
  }
  static const std::string path = fuzz::ScratchPath("map.airhloc");
  static const std::string copy_path = fuzz::ScratchPath("copy.airhloc");
  fuzz::WriteScratch(path, reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());

  Map map;
  std::string error;
  if (!ReadMap(path, options, &map, &error)) {
    AIR_HLOC_FUZZ_CHECK(!error.empty());
    return 0;
  }
  TouchEverything(map);
  // The writer validates first; a map that loaded must be writable and read back the same.
  AIR_HLOC_FUZZ_CHECK(WriteMap(copy_path, map, &error));
  Map again;
  AIR_HLOC_FUZZ_CHECK(ReadMap(copy_path, options, &again, &error));
  ExpectSameMap(map, again);
  TouchEverything(again);
  return 0;
}
