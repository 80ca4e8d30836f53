// The evaluation sweep runs every setting through Localiser::LocaliseFeatures on kept
// matches: its rows must be what the real Localise gives, and its CSVs well formed.
#include "air_hloc/eval/sweep.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "air_hloc/eval/csv_table.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

std::vector<std::string> ReadLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string Field(const std::string& line, int index) {
  std::stringstream ss(line);
  std::string field;
  for (int i = 0; i <= index; ++i) std::getline(ss, field, ',');
  return field;
}

TEST(CsvTable, RowsFollowTheHeaderOrThrow) {
  CsvTable table("a,b,c");
  table.AddRow({"1", "2", "3"});
  EXPECT_EQ(table.text(), "a,b,c\n1,2,3\n");
  EXPECT_EQ(table.num_rows(), 1);
  EXPECT_THROW(table.AddRow({"1", "2"}), std::logic_error);
  EXPECT_THROW(table.AddRow({"1", "2", "3", "4"}), std::logic_error);
  EXPECT_EQ(table.num_rows(), 1);
}

TEST(Sweep, EverySettingAgreesWithTheRealLocalise) {
  const testing::SceneMap& scene = testing::SmallSceneMap();
  SweepOptions options;
  options.hloc_ks = {1, 10};
  options.air_ks = {10};
  options.grid_gammas = {0.3, 0.5};
  options.grid_k = 10;
  options.quiet = true;
  options.base.num_threads = 1;
  options.base.air.mode = RetrievalMode::kAir;
  std::vector<SweepQuery> queries;
  for (size_t i = 0; i < scene.queries.images.size() && queries.size() < 4; i += 5) {
    const PosedImage& im = scene.queries.images[i];
    queries.push_back({im, scene.queries.cameras[im.camera_id]});
  }
  ASSERT_FALSE(queries.empty());
  const std::string out = testing::MakeTempDir("air_hloc_sweep_");
  SweepSummary summary;
  std::string error;
  ASSERT_TRUE(RunSweep(options, scene.map, queries, out, &summary, &error)) << error;

  const int settings = 2 + 3;  // hloc ks, then air, air_ee, air_plus at each AIR k
  EXPECT_EQ(summary.num_settings, settings);
  // The timing pass runs the real Localise per setting and query: same k*, pairs and pose.
  EXPECT_EQ(summary.timing_compared, settings * static_cast<int>(queries.size()));
  EXPECT_EQ(summary.timing_mismatches, 0);

  const std::vector<std::string> runs = ReadLines(out + "/runs.csv");
  ASSERT_EQ(runs.size(), 1 + settings * queries.size());
  int localised = 0;
  for (size_t i = 1; i < runs.size(); ++i) localised += Field(runs[i], 6) == "1";
  EXPECT_GT(localised, 0);  // the comparison covered real poses
  // The threshold grid: the pair in effect plus 3 pairs from {0.3, 0.5}, for two methods.
  EXPECT_EQ(ReadLines(out + "/grid.csv").size(), 1 + 2 * 4 * queries.size());
  const std::vector<std::string> pairs = ReadLines(out + "/pairs.csv");
  EXPECT_EQ(pairs.size(), 1 + 10 * queries.size());  // the top max(k) of each query
  const std::vector<std::string> meta = ReadLines(out + "/sweep_meta.csv");
  ASSERT_FALSE(meta.empty());
  EXPECT_EQ(meta[0], "key,value");
}

TEST(Sweep, BadOptionsAreAnError) {
  SweepOptions options;
  options.air_ks = {0};
  SweepSummary summary;
  std::string error;
  EXPECT_FALSE(RunSweep(options, testing::SmallSceneMap().map, {}, "/nonexistent", &summary,
                        &error));
  EXPECT_NE(error.find("k must be >= 1"), std::string::npos) << error;
}

}  // namespace
}  // namespace air_hloc
