// The command-line tools: bad input gives a non-zero exit and a message naming the file and
// the problem; good input runs the whole chain.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "air_hloc/map/map_file.h"
#include "air_hloc/util/file_util.h"
#include "support/map_bytes.h"
#include "support/test_scene.h"

namespace air_hloc {
namespace {

struct RunResult {
  int exit_code;
  std::string output;
};

RunResult RunTool(const std::string& tool, const std::string& args) {
  const std::string command = std::string(AIR_HLOC_BIN_DIR) + "/" + tool + " " + args + " 2>&1";
  RunResult r{-1, ""};
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), pipe)) > 0) r.output.append(buf, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = testing::MakeTempDir("air_hloc_cli_"); }
  std::string dir_;
};

TEST_F(CliTest, BuildMapReportsMissingDataset) {
  const RunResult r =
      RunTool("air_hloc_build_map", "--dataset /nonexistent/ds --out " + dir_ + "/m");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("/nonexistent/ds"), std::string::npos) << r.output;
  EXPECT_FALSE(FileExists(dir_ + "/m"));
}

TEST_F(CliTest, MissingRequiredFlagIsNamed) {
  const RunResult r = RunTool("air_hloc_build_map", "--dataset /tmp");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
}

TEST_F(CliTest, LocaliseReportsMissingAndCorruptMaps) {
  const std::string& scene = testing::SmallScene();
  RunResult r = RunTool("air_hloc_localise", "--map " + dir_ + "/missing.map --dataset " + scene +
                                                 " --out " + dir_ + "/r.txt");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.map"), std::string::npos) << r.output;
  WriteText(dir_ + "/garbage.map", "this is not a map file at all");
  r = RunTool("air_hloc_localise",
              "--map " + dir_ + "/garbage.map --dataset " + scene + " --out " + dir_ + "/r.txt");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("garbage.map"), std::string::npos) << r.output;
  EXPECT_FALSE(FileExists(dir_ + "/r.txt"));
  r = RunTool("air_hloc_localise", "--map " + dir_ + "/garbage.map --dataset " + scene + " --out " +
                                       dir_ + "/r.txt --mode sometimes");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--mode"), std::string::npos) << r.output;
}

TEST_F(CliTest, LocaliseReportsACraftedMapInsteadOfCrashing) {
  // A valid map whose PCA mean claims 5 rows of no columns, with the checksum fixed up.
  Map map;
  std::string error;
  const std::string path = dir_ + "/crafted.map";
  ASSERT_TRUE(WriteMap(path, map, &error)) << error;
  std::string bytes;
  ASSERT_TRUE(ReadFileToString(path, &bytes, &error)) << error;
  ASSERT_TRUE(WriteFileAtomically(path, testing::ForgeArrayShape(bytes, "VPMN", 5, 0), &error));
  const RunResult r =
      RunTool("air_hloc_localise", "--map " + path + " --dataset " + testing::SmallScene() +
                                       " --out " + dir_ + "/r.txt");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("crafted.map: corrupted map file"), std::string::npos) << r.output;
}

TEST_F(CliTest, LocaliseReportsMalformedQueryList) {
  WriteText(dir_ + "/queries.txt", "a.jpg PINHOLE 640 480 500 500 320\n");
  const RunResult r =
      RunTool("air_hloc_localise", "--map " + dir_ + "/x.map --queries " + dir_ +
                                       "/queries.txt --images " + dir_ + " --out " + dir_ + "/r");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("queries.txt"), std::string::npos) << r.output;
}

TEST_F(CliTest, EvaluateReportsMalformedResults) {
  WriteText(dir_ + "/results.txt", "seq-03/frame-000000.color.jpg 1 0 0\n");
  const RunResult r = RunTool(
      "air_hloc_evaluate", "--results " + dir_ + "/results.txt --dataset " + testing::SmallScene());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("results.txt"), std::string::npos) << r.output;
}

TEST_F(CliTest, WholeChainRuns) {
  const std::string scene = dir_ + "/scene";
  RunResult r =
      RunTool("air_hloc_generate_scene",
              "--out " + scene + " --seed 3 --db-frames-per-seq 15 --query-frames-per-seq 6");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunTool("air_hloc_build_map",
              "--dataset " + scene + " --out " + dir_ + "/m.map --vlad-clusters 16 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunTool("air_hloc_localise", "--map " + dir_ + "/m.map --dataset " + scene + " --out " +
                                       dir_ + "/r.txt --log " + dir_ + "/log.csv --quiet --k 5");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::ifstream log(dir_ + "/log.csv");
  std::string header;
  std::getline(log, header);
  EXPECT_EQ(header.rfind("name,score,difficulty,k,k_star,matches,inliers,success,t_features_ms,"
                         "t_retrieval_ms,t_matching_ms,t_pose_ms",
                         0),
            0u)
      << header;
  int rows = 0;
  for (std::string line; std::getline(log, line);) rows += !line.empty();
  EXPECT_GT(rows, 0);
  r = RunTool("air_hloc_evaluate", "--results " + dir_ + "/r.txt --dataset " + scene +
                                       " --per-query " + dir_ + "/per_query.csv");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("ATE_med"), std::string::npos) << r.output;
  // One row per test query, errors of the localised ones finite and small.
  std::ifstream per_query(dir_ + "/per_query.csv");
  std::getline(per_query, header);
  EXPECT_EQ(header, "name,condition,localised,ate_m,are_deg");
  int queries = 0, localised = 0;
  for (std::string line; std::getline(per_query, line);) {
    if (line.empty()) continue;
    ++queries;
    if (line.find(",1,") != std::string::npos) {
      ++localised;
      const double ate = std::stod(line.substr(line.find(",1,") + 3));
      EXPECT_LT(ate, 0.05) << line;
    }
  }
  EXPECT_EQ(queries, rows);
  EXPECT_GT(localised, 0);
}

}  // namespace
}  // namespace air_hloc
