// The command-line tools: bad input gives a non-zero exit and a message naming the file and
// the problem; good input runs the whole chain.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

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

TEST_F(CliTest, LocaliseReportsBadSimulatedPriorFlags) {
  const std::string base =
      "--map " + dir_ + "/none.map --dataset " + dir_ + " --out " + dir_ + "/r.txt ";
  RunResult r = RunTool("air_hloc_localise", base + "--sim-prior-current");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("need --sim-prior"), std::string::npos) << r.output;
  r = RunTool("air_hloc_localise",
              base + "--sim-prior 0.1,2 --sim-prior-poses " + dir_ + "/no.txt");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--sim-prior-poses"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("no.txt"), std::string::npos) << r.output;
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
  // Mapping images that are not there: a clear error, and the map is left as it was.
  std::string before, after, read_error;
  ASSERT_TRUE(ReadFileToString(dir_ + "/m.map", &before, &read_error)) << read_error;
  r = RunTool("air_hloc_calibrate",
              "--map " + dir_ + "/m.map --quiet --trust-images " + dir_ + "/no_such_dataset");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("cannot read mapping image"), std::string::npos) << r.output;
  ASSERT_TRUE(ReadFileToString(dir_ + "/m.map", &after, &read_error)) << read_error;
  EXPECT_TRUE(before == after);
  // Calibration in place, with the cropped, other-view and degraded pseudo-queries: five
  // per mapping image.
  r = RunTool("air_hloc_calibrate", "--map " + dir_ +
                                        "/m.map --quiet --trust-crops --trust-other-views "
                                        "--trust-images " +
                                        scene + " --trust-samples " + dir_ + "/samples.csv");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("gamma_low"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(" x 5 in "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("view_agreement="), std::string::npos) << r.output;
  std::string samples;
  ASSERT_TRUE(ReadFileToString(dir_ + "/samples.csv", &samples, &read_error)) << read_error;
  EXPECT_NE(samples.find(",other_view,"), std::string::npos);
  r = RunTool("air_hloc_localise", "--map " + dir_ + "/m.map --dataset " + scene + " --out " +
                                       dir_ + "/r.txt --log " + dir_ + "/log.csv --quiet --k 5" +
                                       " --covariance-out " + dir_ + "/cov.csv");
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
  // A simulated prior from given poses (the localised ones), trust only: every query after
  // a sequence's first that has a pose there is compared with it.
  r = RunTool("air_hloc_localise",
              "--map " + dir_ + "/m.map --dataset " + scene + " --out " + dir_ + "/rp.txt --log " +
                  dir_ + "/log_prior.csv --quiet --k 5 --sim-prior 0.05,1 --sim-prior-current " +
                  "--sim-prior-no-rerank --sim-prior-poses " + dir_ + "/r.txt");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::string prior_log;
  ASSERT_TRUE(ReadFileToString(dir_ + "/log_prior.csv", &prior_log, &read_error)) << read_error;
  EXPECT_NE(prior_log.find(",prior_mahalanobis2,prior_supported,"), std::string::npos);
  int compared = 0;
  {
    std::istringstream in(prior_log);
    std::string line;
    std::getline(in, line);
    const size_t column =
        std::count(line.begin(), line.begin() + line.find("prior_mahalanobis2"), ',');
    for (; std::getline(in, line);) {
      std::stringstream fields(line);
      std::string field;
      for (size_t c = 0; c <= column; ++c) std::getline(fields, field, ',');
      compared += std::stod(field) >= 0;
    }
  }
  EXPECT_GT(compared, 0);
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

  // With covariances: a NEES line for all queries and one for each condition row.
  r = RunTool("air_hloc_evaluate", "--results " + dir_ + "/r.txt --dataset " + scene +
                                       " --covariances " + dir_ + "/cov.csv --per-query " + dir_ +
                                       "/per_query_nees.csv");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("\nNEES: "), std::string::npos) << r.output;
  // Each localised query's NEES, a finite non-negative number, in the last column.
  std::ifstream with_nees(dir_ + "/per_query_nees.csv");
  std::getline(with_nees, header);
  EXPECT_EQ(header, "name,condition,localised,ate_m,are_deg,nees");
  int with_value = 0;
  for (std::string line; std::getline(with_nees, line);) {
    if (line.find(",1,") == std::string::npos) continue;
    const double nees = std::stod(line.substr(line.rfind(',') + 1));
    EXPECT_TRUE(std::isfinite(nees) && nees >= 0) << line;
    ++with_value;
  }
  EXPECT_EQ(with_value, localised);
  std::istringstream lines(r.output);
  std::getline(lines, header);  // the column names
  int conditions = 0;
  for (std::string line; std::getline(lines, line);) {
    const std::string label = line.substr(0, line.find(' '));
    if (label.empty() || label == "all" || label == "NEES" || label.rfind("NEES", 0) == 0) continue;
    ++conditions;
    EXPECT_NE(r.output.find("\nNEES " + label + ": "), std::string::npos) << label << "\n"
                                                                          << r.output;
  }
  EXPECT_GT(conditions, 1) << r.output;  // the generated queries are day, blur and night
}

// Position errors (m) per query from air_hloc_evaluate --per-query; inf where not localised.
std::vector<double> QueryErrors(const std::string& results, const std::string& scene,
                                const std::string& csv) {
  const RunResult r = RunTool(
      "air_hloc_evaluate", "--results " + results + " --dataset " + scene + " --per-query " + csv);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  std::vector<double> errors;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header: name,condition,localised,ate_m,are_deg
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::string name, condition, localised, ate;
    std::getline(fields, name, ',');
    std::getline(fields, condition, ',');
    std::getline(fields, localised, ',');
    std::getline(fields, ate, ',');
    errors.push_back(localised == "1" ? std::stod(ate) : INFINITY);
  }
  return errors;
}

// The query list with each camera replaced by the pinhole of the same K (the first four
// parameters: fx fy cx cy), as a node that ignored the distortion would use.
std::string PinholeQueryList(const std::string& list) {
  std::ifstream in(list);
  std::string out;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream tokens(line);
    std::string name, model, w, h, fx, fy, cx, cy;
    tokens >> name >> model >> w >> h >> fx >> fy >> cx >> cy;
    out += name + " PINHOLE " + w + " " + h + " " + fx + " " + fy + " " + cx + " " + cy + "\n";
  }
  return out;
}

int CountBelow(const std::vector<double>& errors, double limit) {
  return static_cast<int>(
      std::count_if(errors.begin(), errors.end(), [&](double e) { return e < limit; }));
}

// Queries from a fisheye (equidistant) and a rational_polynomial camera against a map of
// pinhole images: through hloc query lists with their own model they localise; with the
// pinhole of the same K (the distortion ignored) fewer do, and less accurately.
TEST_F(CliTest, DistortedQueriesLocaliseWithTheirModelNotAsPinhole) {
  const std::string common =
      " --seed 3 --db-frames-per-seq 15 --query-frames-per-seq 8 --hard-query-fraction 0";
  const struct {
    std::string name, args;
  } cameras[] = {
      {"fisheye",
       "--query-model OPENCV_FISHEYE --query-focal 300 --query-distortion -0.01 0.04 -0.04 "
       "0.008"},
      {"rational",
       "--query-model FULL_OPENCV --query-distortion 8.53 3.96 -0.00017 0.00029 0.156 8.89 "
       "6.26 0.84"},
  };
  bool have_map = false;
  for (const auto& camera : cameras) {
    SCOPED_TRACE(camera.name);
    const std::string scene = dir_ + "/" + camera.name;
    RunResult r = RunTool("air_hloc_generate_scene", "--out " + scene + common + " " + camera.args);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    // The mapping frames are the same pinhole images in both scenes: one map serves both.
    if (!have_map) {
      r = RunTool("air_hloc_build_map",
                  "--dataset " + scene + " --out " + dir_ + "/m.map --vlad-clusters 16 --quiet");
      ASSERT_EQ(r.exit_code, 0) << r.output;
      have_map = true;
    }
    const std::string list = scene + "/queries_with_intrinsics.txt";
    WriteText(dir_ + "/pinhole.txt", PinholeQueryList(list));
    std::vector<double> errors[2];
    const std::string lists[2] = {list, dir_ + "/pinhole.txt"};
    for (int i = 0; i < 2; ++i) {
      const std::string results = dir_ + "/r" + std::to_string(i) + ".txt";
      r = RunTool("air_hloc_localise", "--map " + dir_ + "/m.map --queries " + lists[i] +
                                           " --images " + scene + " --out " + results +
                                           " --quiet --k 5");
      ASSERT_EQ(r.exit_code, 0) << r.output;
      errors[i] = QueryErrors(results, scene, dir_ + "/pq.csv");
      ASSERT_EQ(errors[i].size(), 8u);
    }
    const std::vector<double>& model = errors[0];
    const std::vector<double>& pinhole = errors[1];
    for (int i = 0; i < 8; ++i)
      std::printf("  %s query %d: model %.4f m, pinhole %.4f m\n", camera.name.c_str(), i, model[i],
                  pinhole[i]);
    EXPECT_GE(CountBelow(model, 0.05), 6);
    EXPECT_LT(CountBelow(pinhole, 0.05), CountBelow(model, 0.05));
  }
}

}  // namespace
}  // namespace air_hloc
