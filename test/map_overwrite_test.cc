// A memory-mapped map whose file is overwritten in place (cp, scp, truncate) while it is
// loaded: the Map must keep what it loaded, never SIGBUS, and never read a 3D id out of
// range. Real overwrites by another process (cp, truncate), as a user would do them.
#include <gtest/gtest.h>

#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "support/temp_dir.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

struct Snapshot {
  std::vector<float> keypoints;
  std::vector<int64_t> point3d_ids;
  DescriptorMatrix descriptors;
};

Snapshot Take(const Map& map) {
  Snapshot s;
  for (int i = 0; i < map.NumImages(); ++i) {
    const ImageFeatureView view = map.Features(i);
    s.keypoints.insert(s.keypoints.end(), view.keypoints, view.keypoints + 2 * view.size);
    s.point3d_ids.insert(s.point3d_ids.end(), view.point3d_ids, view.point3d_ids + view.size);
  }
  DescriptorMatrix scratch;
  s.descriptors = map.Descriptors(map.NumImages() - 1, &scratch);
  return s;
}

void ExpectSame(const Snapshot& a, const Snapshot& b) {
  EXPECT_EQ(a.keypoints, b.keypoints);
  EXPECT_EQ(a.point3d_ids, b.point3d_ids);
  EXPECT_TRUE(a.descriptors == b.descriptors);
}

class MapOverwriteTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const Map& built = testing::SmallSceneMap().map;
    ASSERT_GT(built.NumImages(), 0);
    path_ = dir_.path() + "/scene.map";
    std::string error;
    ASSERT_TRUE(WriteMap(path_, built, &error)) << error;
    // Another valid map of another size, to copy over the loaded one.
    Map other = built;
    other.images.resize(other.images.size() / 2);
    other.global_descriptors.conservativeResize(other.NumImages(), Eigen::NoChange);
    other_path_ = dir_.path() + "/other.map";
    ASSERT_TRUE(WriteMap(other_path_, other, &error)) << error;
    MapLoadOptions options;
    options.memory_map = true;
    ASSERT_TRUE(ReadMap(path_, options, &map_, &error)) << error;
    ASSERT_TRUE(map_.IsMemoryMapped());
    if (!map_.mapped_features->unguarded_reason.empty()) {
      GTEST_SKIP() << "no lease on this file system: " << map_.mapped_features->unguarded_reason;
    }
    before_ = Take(map_);
  }

  void Run(const std::string& command) { ASSERT_EQ(std::system(command.c_str()), 0) << command; }

  testing::TempDir dir_;
  std::string path_, other_path_;
  Map map_;
  Snapshot before_;
};

TEST_F(MapOverwriteTest, CopyOverTheFileKeepsTheLoadedMap) {
  Run("cp '" + other_path_ + "' '" + path_ + "'");
  ExpectSame(before_, Take(map_));
  std::string error;
  EXPECT_TRUE(map_.Validate(&error)) << error;
}

TEST_F(MapOverwriteTest, TruncationDoesNotRaiseSigbus) {
  // A shell redirect: a blocking open with O_TRUNC, as cp and scp make.
  Run("head -c 100 /dev/zero > '" + path_ + "'");
  ExpectSame(before_, Take(map_));  // reads every page past the new end
}

TEST_F(MapOverwriteTest, NonBlockingTruncateFailsOnceThenSucceeds) {
  // truncate(1) opens with O_NONBLOCK: the kernel refuses that open while the lease is
  // held (EWOULDBLOCK) and starts the break; once the mapping is copied a retry goes through.
  Run("for i in $(seq 100); do truncate -s 100 '" + path_ +
      "' 2>/dev/null && exit 0; sleep 0.05; done; exit 1");
  ExpectSame(before_, Take(map_));
}

TEST_F(MapOverwriteTest, GarbageWrittenInPlaceIsNotSeenAndTheMapStillLocalises) {
  Run("dd if=/dev/urandom of='" + path_ + "' bs=4096 count=64 conv=notrunc status=none");
  ExpectSame(before_, Take(map_));
  const PosedImageSet& queries = testing::SmallSceneMap().queries;
  const PosedImage& q = queries.images.front();
  LocaliserOptions options;
  options.num_threads = 1;
  Localiser localiser(map_, options);
  LocaliseResult r;
  ASSERT_TRUE(localiser.Localise(cv::imread(q.image_path), queries.cameras[q.camera_id], &r));
  EXPECT_TRUE(r.localised()) << r.message;
}

TEST_F(MapOverwriteTest, ACopyOfTheMapSurvivesTheOriginalAndTheOverwrite) {
  Map copy = map_;
  map_ = Map();
  Run("cp '" + other_path_ + "' '" + path_ + "'");
  ExpectSame(before_, Take(copy));
}

}  // namespace
}  // namespace air_hloc
