#include "air_hloc/dataset/hloc_io.h"

#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "support/temp_dir.h"

namespace air_hloc {
namespace {

namespace fs = std::filesystem;

using testing::TempDir;
using testing::WriteText;

struct ModelCase {
  std::string line;
  CameraModel model;
  std::vector<double> params;
};

TEST(HlocIoTest, ParsesEveryCameraModel) {
  const std::vector<ModelCase> cases = {
      {"a.jpg SIMPLE_PINHOLE 640 480 500 320 240", CameraModel::kSimplePinhole, {500, 320, 240}},
      {"b.jpg PINHOLE 640 480 500 510 320 240", CameraModel::kPinhole, {500, 510, 320, 240}},
      {"c.jpg SIMPLE_RADIAL 640 480 500 320 240 0.01",
       CameraModel::kSimpleRadial,
       {500, 320, 240, 0.01}},
      {"d.jpg RADIAL 640 480 500 320 240 0.01 -0.002",
       CameraModel::kRadial,
       {500, 320, 240, 0.01, -0.002}},
      {"seq-05/frame-000001.color.jpg OPENCV 1024 768 800 801 511.5 383.5 0.1 -0.05 0.001 "
       "-0.002",
       CameraModel::kOpenCV,
       {800, 801, 511.5, 383.5, 0.1, -0.05, 0.001, -0.002}},
      {"f.jpg OPENCV_FISHEYE 848 800 286 286.5 424 400 -0.01 0.04 -0.04 0.008",
       CameraModel::kOpenCVFisheye,
       {286, 286.5, 424, 400, -0.01, 0.04, -0.04, 0.008}},
      {"g.jpg FULL_OPENCV 640 480 500 501 320 240 0.3 -0.1 0.001 0.002 0.01 0.6 -0.05 0.02",
       CameraModel::kFullOpenCV,
       {500, 501, 320, 240, 0.3, -0.1, 0.001, 0.002, 0.01, 0.6, -0.05, 0.02}},
  };
  for (const ModelCase& c : cases) {
    QueryEntry entry;
    std::string error;
    ASSERT_TRUE(ParseQueryLine(c.line, &entry, &error)) << c.line << ": " << error;
    EXPECT_EQ(entry.name, c.line.substr(0, c.line.find(' ')));
    EXPECT_EQ(entry.camera.model, c.model);
    EXPECT_EQ(entry.camera.params, c.params);
    EXPECT_GT(entry.camera.width, 0);
    EXPECT_GT(entry.camera.height, 0);
  }
  QueryEntry entry;
  std::string error;
  ASSERT_TRUE(ParseQueryLine("x.png PINHOLE 320 240 250 251 159.5 119.5", &entry, &error));
  EXPECT_EQ(entry.camera.width, 320);
  EXPECT_EQ(entry.camera.height, 240);
}

TEST(HlocIoTest, RejectsMalformedQueryLines) {
  const std::vector<std::string> bad = {
      "a.jpg PINHOLE 640 480 500 510 320",                     // too few params
      "a.jpg PINHOLE 640 480 500 510 320 240 0.1",             // too many params
      "a.jpg OPENCV_FISHEYE 640 480 500 500 320 240 0.1 0 0",  // k4 missing
      "my image.jpg PINHOLE 640 480 500 510 320 240",          // name with a space
      "a.jpg FISHEYE 640 480 500 320 240",                     // unknown model
      "a.jpg PINHOLE 640.5 480 500 510 320 240",               // non-integer width
      "a.jpg PINHOLE -640 480 500 510 320 240",                // negative width
      "a.jpg PINHOLE 640 480 500 nan 320 240",                 // not finite
      "a.jpg PINHOLE 640 480 500 5x0 320 240",                 // not a number
      "a.jpg PINHOLE 640",                                     // truncated
  };
  for (const std::string& line : bad) {
    QueryEntry entry;
    std::string error;
    EXPECT_FALSE(ParseQueryLine(line, &entry, &error)) << line;
    EXPECT_FALSE(error.empty()) << line;
  }
  std::string error;
  QueryEntry entry;
  EXPECT_FALSE(ParseQueryLine("a.jpg PINHOLE 640 480 500 510 320", &entry, &error));
  EXPECT_NE(error.find("4"), std::string::npos) << error;  // names the expected count
}

TEST(HlocIoTest, ReadQueryListReportsFileAndLine) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string path = dir.path() + "/queries.txt";
  WriteText(path,
            "# hloc query list\n"
            "q1.jpg SIMPLE_RADIAL 640 480 500 320 240 0.0\r\n"
            "\n"
            "q2.jpg PINHOLE 640 480 500 500 320 240\n");
  std::vector<QueryEntry> queries;
  std::string error;
  ASSERT_TRUE(ReadQueryList(path, &queries, &error)) << error;
  ASSERT_EQ(queries.size(), 2u);
  EXPECT_EQ(queries[0].name, "q1.jpg");
  EXPECT_EQ(queries[1].camera.model, CameraModel::kPinhole);

  WriteText(path, "q1.jpg PINHOLE 640 480 500 500 320 240\n\nq2.jpg PINHOLE 640 480 500\n");
  EXPECT_FALSE(ReadQueryList(path, &queries, &error));
  EXPECT_NE(error.find(path + ":3"), std::string::npos) << error;

  WriteText(path,
            "q1.jpg PINHOLE 640 480 500 500 320 240\nq1.jpg PINHOLE 640 480 500 500 320 240\n");
  EXPECT_FALSE(ReadQueryList(path, &queries, &error));
  EXPECT_NE(error.find(path + ":2"), std::string::npos) << error;

  EXPECT_FALSE(ReadQueryList(dir.path() + "/missing.txt", &queries, &error));
  EXPECT_NE(error.find("missing.txt"), std::string::npos) << error;
}

TEST(HlocIoTest, ResultsRoundTripExactly) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  std::vector<PoseResult> results;
  for (int i = 0; i < 50; ++i) {
    PoseResult r;
    r.name = "seq-0" + std::to_string(i % 3) + "/frame-" + std::to_string(i) + ".color.jpg";
    r.cam_from_world.rotation =
        Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
    r.cam_from_world.translation = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) * 10.0;
    results.push_back(r);
  }
  const std::string path = dir.path() + "/results.txt";
  std::string error;
  ASSERT_TRUE(WriteResults(path, results, &error)) << error;
  // Atomic write leaves no temporary file behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);

  std::vector<PoseResult> read;
  ASSERT_TRUE(ReadResults(path, &read, &error)) << error;
  ASSERT_EQ(read.size(), results.size());
  for (size_t i = 0; i < results.size(); ++i) {
    EXPECT_EQ(read[i].name, results[i].name);
    EXPECT_EQ(read[i].cam_from_world.rotation.coeffs(),
              results[i].cam_from_world.rotation.coeffs());
    EXPECT_EQ(read[i].cam_from_world.translation, results[i].cam_from_world.translation);
  }

  // Empty results (nothing localised) are a valid file.
  ASSERT_TRUE(WriteResults(path, {}, &error)) << error;
  ASSERT_TRUE(ReadResults(path, &read, &error)) << error;
  EXPECT_TRUE(read.empty());
}

TEST(HlocIoTest, RejectsMalformedResults) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const std::string path = dir.path() + "/results.txt";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"a.jpg 1 0 0 0 1 2 3\nb.jpg 1 0 0 0 1 2\n", ":2"},      // 7 fields
      {"a.jpg 1 0 0 0 1 2 3 4\n", ":1"},                       // 9 fields
      {"# header\na.jpg 1 0 0 0 1 2 x\n", ":2"},               // not a number
      {"a.jpg 0 0 0 0 1 2 3\n", ":1"},                         // zero quaternion
      {"a.jpg 2 0 0 0 1 2 3\n", ":1"},                         // not unit
      {"a.jpg 1 0 0 0 1 2 inf\n", ":1"},                       // not finite
      {"a.jpg 1 0 0 0 1 2 3\n\na.jpg 1 0 0 0 1 2 3\n", ":3"},  // duplicate
  };
  for (const auto& c : cases) {
    WriteText(path, c.first);
    std::vector<PoseResult> read;
    std::string error;
    EXPECT_FALSE(ReadResults(path, &read, &error)) << c.first;
    EXPECT_NE(error.find(path + c.second), std::string::npos) << c.first << " -> " << error;
  }

  PoseResult spaced;
  spaced.name = "my frame.jpg";
  std::string error;
  EXPECT_FALSE(WriteResults(dir.path() + "/out.txt", {spaced}, &error));
  EXPECT_FALSE(fs::exists(dir.path() + "/out.txt"));
  EXPECT_FALSE(WriteResults(dir.path() + "/no/such/dir/out.txt", {}, &error));
  EXPECT_FALSE(error.empty());
}

TEST(HlocIoTest, CovariancesRoundTripAndBadOnesAreRejected) {
  TempDir dir;
  const std::string path = dir.path() + "/cov.txt";
  PoseCovariance c;
  c.name = "seq-05/frame-000001.color.jpg";
  Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random();
  c.covariance = a * a.transpose() * 1e-5;
  std::string error;
  ASSERT_TRUE(WriteCovariances(path, {c}, &error)) << error;
  std::vector<PoseCovariance> read;
  ASSERT_TRUE(ReadCovariances(path, &read, &error)) << error;
  ASSERT_EQ(read.size(), 1u);
  EXPECT_EQ(read[0].name, c.name);
  EXPECT_EQ(read[0].covariance, c.covariance);

  std::string row = "a.jpg";
  for (int k = 0; k < 36; ++k) row += k % 7 == 0 ? " 1" : " 0";
  std::string asym = "a.jpg 1 2";
  for (int k = 2; k < 36; ++k) asym += k % 7 == 0 ? " 1" : " 0";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {row + " 0\n", "36 covariance entries"},
      {row.substr(0, row.size() - 2) + " x\n", "not a finite number"},
      {asym + "\n", "not symmetric"},
      {row + "\n" + row + "\n", "twice"},
  };
  for (const auto& bad : cases) {
    WriteText(path, bad.first);
    EXPECT_FALSE(ReadCovariances(path, &read, &error)) << bad.first;
    EXPECT_NE(error.find(bad.second), std::string::npos) << error;
  }
}

}  // namespace
}  // namespace air_hloc
