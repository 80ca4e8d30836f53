#include "air_hloc/pose/p3p.h"

#include <gtest/gtest.h>

#include <random>

namespace air_hloc {
namespace {

struct Problem {
  Rigid3d cam_from_world;
  Eigen::Vector3d bearings[3];
  Eigen::Vector3d points[3];
};

Problem RandomProblem(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  Problem p;
  const Eigen::Quaterniond q(Eigen::Vector4d(u(*rng), u(*rng), u(*rng), u(*rng)).normalized());
  p.cam_from_world = Rigid3d(q, 5.0 * Eigen::Vector3d(u(*rng), u(*rng), u(*rng)));
  const Rigid3d world_from_cam = p.cam_from_world.Inverse();
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d pc(u(*rng), u(*rng), 4.0 + 3.0 * u(*rng));
    p.bearings[i] = pc.normalized();
    p.points[i] = world_from_cam * pc;
  }
  return p;
}

double PoseDistance(const Rigid3d& a, const Rigid3d& b) {
  return (a.rotation.toRotationMatrix() - b.rotation.toRotationMatrix()).norm() +
         (a.translation - b.translation).norm();
}

TEST(P3PTest, RecoversGroundTruthAmongSolutions) {
  std::mt19937 rng(42);
  std::vector<Rigid3d> solutions;
  int found = 0;
  const int trials = 2000;
  for (int t = 0; t < trials; ++t) {
    const Problem p = RandomProblem(&rng);
    const int n = SolveP3P(p.bearings, p.points, &solutions);
    ASSERT_EQ(n, static_cast<int>(solutions.size()));
    ASSERT_LE(n, 4);
    double best = 1e9;
    for (const Rigid3d& s : solutions) {
      best = std::min(best, PoseDistance(s, p.cam_from_world));
      // Every solution explains the three rays exactly, in front of the camera.
      for (int i = 0; i < 3; ++i) {
        const Eigen::Vector3d pc = s * p.points[i];
        EXPECT_GT(pc.z(), 0);
        EXPECT_LT((pc.normalized() - p.bearings[i]).norm(), 1e-6);
      }
    }
    if (best < 1e-7) ++found;
  }
  // Lambda Twist is essentially always exact on generic configurations.
  EXPECT_GE(found, trials - 2);
}

TEST(P3PTest, AcceptsUnnormalisedBearings) {
  std::mt19937 rng(7);
  Problem p = RandomProblem(&rng);
  for (int i = 0; i < 3; ++i) p.bearings[i] *= 3.7 + i;
  std::vector<Rigid3d> solutions;
  ASSERT_GT(SolveP3P(p.bearings, p.points, &solutions), 0);
  double best = 1e9;
  for (const Rigid3d& s : solutions) best = std::min(best, PoseDistance(s, p.cam_from_world));
  EXPECT_LT(best, 1e-8);
}

TEST(P3PTest, ClearsOutputAndRejectsCollinearPoints) {
  std::mt19937 rng(9);
  Problem p = RandomProblem(&rng);
  std::vector<Rigid3d> solutions(7);
  ASSERT_GT(SolveP3P(p.bearings, p.points, &solutions), 0);
  ASSERT_LE(solutions.size(), 4u);
  // Collinear world points: the pose is not determined.
  p.points[2] = 0.3 * p.points[0] + 0.7 * p.points[1];
  EXPECT_EQ(SolveP3P(p.bearings, p.points, &solutions), 0);
  EXPECT_TRUE(solutions.empty());
  // Zero bearing.
  p = RandomProblem(&rng);
  p.bearings[1].setZero();
  EXPECT_EQ(SolveP3P(p.bearings, p.points, &solutions), 0);
}

}  // namespace
}  // namespace air_hloc
