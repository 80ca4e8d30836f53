#include "air_hloc/retrieval/vlad.h"

#include <gtest/gtest.h>

#include <random>
#include <stdexcept>

#include "air_hloc/retrieval/index.h"

namespace air_hloc {
namespace {

constexpr int kDim = 32;

// Synthetic "images": descriptors drawn around a shared vocabulary of visual words with
// image-specific word frequencies, non-negative and unit-norm like RootSIFT.
class VladTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0, 1);
    words_.resize(24, kDim);
    for (int w = 0; w < words_.rows(); ++w)
      for (int c = 0; c < kDim; ++c) words_(w, c) = u(rng) * u(rng);
    words_.rowwise().normalize();
    for (int i = 0; i < 30; ++i) images_.push_back(MakeImage(&rng, 150 + 10 * (i % 5)));
  }

  DescriptorMatrix MakeImage(std::mt19937* rng, int n) const {
    std::uniform_real_distribution<float> u(0, 1);
    std::normal_distribution<float> noise(0, 0.05f);
    std::vector<double> weights(words_.rows());
    for (double& w : weights) w = std::pow(u(*rng), 4.0);
    std::discrete_distribution<int> pick(weights.begin(), weights.end());
    DescriptorMatrix m(n, kDim);
    for (int i = 0; i < n; ++i) {
      const int w = pick(*rng);
      for (int c = 0; c < kDim; ++c) m(i, c) = std::max(0.f, words_(w, c) + noise(*rng));
    }
    m.rowwise().normalize();
    return m;
  }

  // A perturbed copy: most descriptors jittered, a few replaced, order shuffled.
  DescriptorMatrix Perturb(const DescriptorMatrix& m, uint32_t seed) const {
    std::mt19937 rng(seed);
    std::normal_distribution<float> noise(0, 0.02f);
    DescriptorMatrix out = m;
    for (int i = 0; i < out.rows(); ++i)
      for (int c = 0; c < kDim; ++c) out(i, c) = std::max(0.f, out(i, c) + noise(rng));
    out.rowwise().normalize();
    std::vector<int> perm(out.rows());
    std::iota(perm.begin(), perm.end(), 0);
    std::shuffle(perm.begin(), perm.end(), rng);
    DescriptorMatrix shuffled(out.rows(), kDim);
    for (int i = 0; i < out.rows(); ++i) shuffled.row(i) = out.row(perm[i]);
    return shuffled;
  }

  std::vector<const DescriptorMatrix*> Training() const {
    std::vector<const DescriptorMatrix*> t;
    for (const DescriptorMatrix& m : images_) t.push_back(&m);
    return t;
  }

  VladModel Train(VladOptions options) const {
    VladModel model;
    std::string error;
    EXPECT_TRUE(TrainVlad(options, Training(), &model, &error)) << error;
    return model;
  }

  DescriptorMatrix words_;
  std::vector<DescriptorMatrix> images_;
};

VladOptions Small() {
  VladOptions o;
  o.num_clusters = 8;
  o.kmeans_iterations = 20;
  o.pca_dim = 0;  // raw VLAD unless a test asks for PCA
  return o;
}

TEST_F(VladTest, UnitNormAndSelfSimilarity) {
  const VladModel model = Train(Small());
  ASSERT_EQ(model.centers.rows(), 8);
  ASSERT_EQ(model.centers.cols(), kDim);
  EXPECT_EQ(model.OutputDim(), 8 * kDim);
  const Eigen::VectorXf a = EncodeVlad(model, images_[0]);
  const Eigen::VectorXf a_again = EncodeVlad(model, DescriptorMatrix(images_[0]));
  ASSERT_EQ(a.size(), model.OutputDim());
  EXPECT_NEAR(a.norm(), 1.f, 1e-5);
  EXPECT_NEAR(a.dot(a_again), 1.f, 1e-5);
  for (size_t i = 1; i < images_.size(); ++i) {
    const Eigen::VectorXf b = EncodeVlad(model, images_[i]);
    EXPECT_NEAR(b.norm(), 1.f, 1e-5);
    EXPECT_LT(a.dot(b), 0.99f) << "image " << i;
  }
}

TEST_F(VladTest, OrderInvariantAndRetrievesPerturbedCopies) {
  for (int pca_dim : {0, 12}) {
    VladOptions options = Small();
    options.pca_dim = pca_dim;
    const VladModel model = Train(options);
    DescriptorMatrix db(images_.size(), model.OutputDim());
    for (size_t i = 0; i < images_.size(); ++i) db.row(i) = EncodeVlad(model, images_[i]);
    int correct = 0;
    for (size_t i = 0; i < images_.size(); ++i) {
      const Eigen::VectorXf q = EncodeVlad(model, Perturb(images_[i], uint32_t(i)));
      EXPECT_NEAR(q.norm(), 1.f, 1e-5);
      correct += RetrieveAll(db, q)[0].image_idx == int(i);
    }
    EXPECT_GE(correct, int(images_.size()) - 1) << "pca_dim " << pca_dim;
  }
}

TEST_F(VladTest, PcaWhitening) {
  VladOptions options = Small();
  options.pca_dim = 12;
  options.whitening = 1.0;
  const VladModel model = Train(options);
  EXPECT_EQ(model.OutputDim(), 12);
  EXPECT_EQ(model.pca_projection.rows(), 12);
  EXPECT_EQ(model.pca_projection.cols(), 8 * kDim);
  EXPECT_EQ(model.pca_mean.size(), 8 * kDim);
  // Whitening: the training VLADs projected (before the final L2) have ~identity
  // covariance, up to the dropped common scale.
  VladModel raw = model;
  raw.pca_projection.resize(0, 0);
  raw.pca_mean.resize(0);
  Eigen::MatrixXd projected(images_.size(), 12);
  for (size_t i = 0; i < images_.size(); ++i) {
    const Eigen::VectorXf v = EncodeVlad(raw, images_[i]);
    projected.row(i) = (model.pca_projection * (v - model.pca_mean)).cast<double>().transpose();
  }
  const Eigen::MatrixXd centered = projected.rowwise() - projected.colwise().mean();
  const Eigen::MatrixXd cov = centered.transpose() * centered;
  const double scale = cov(0, 0);
  EXPECT_GT(scale, 0);
  EXPECT_TRUE(cov.isApprox(scale * Eigen::MatrixXd::Identity(12, 12), 1e-3));

  // Without whitening the projection is a rotation: orthonormal rows, variances decreasing.
  options.whitening = 0.0;
  const VladModel plain = Train(options);
  const Eigen::MatrixXf gram = plain.pca_projection * plain.pca_projection.transpose();
  EXPECT_TRUE(gram.isApprox(Eigen::MatrixXf::Identity(12, 12), 1e-3f));
  Eigen::VectorXd variance = Eigen::VectorXd::Zero(12);
  for (size_t i = 0; i < images_.size(); ++i) {
    const Eigen::VectorXf v = EncodeVlad(raw, images_[i]);
    variance +=
        (plain.pca_projection * (v - plain.pca_mean)).cast<double>().array().square().matrix();
  }
  for (int p = 1; p < 12; ++p) EXPECT_GE(variance[p - 1], variance[p] * 0.999);

  // More dimensions than training images allow is clamped to the rank (n - 1).
  options.pca_dim = 1000;
  EXPECT_EQ(Train(options).OutputDim(), int(images_.size()) - 1);
}

TEST_F(VladTest, DeterministicForSeed) {
  VladOptions options = Small();
  options.max_training_descriptors = 1000;  // forces subsampling
  options.seed = 42;
  const VladModel a = Train(options);
  const VladModel b = Train(options);
  EXPECT_TRUE(a.centers == b.centers);
  options.seed = 43;
  const VladModel c = Train(options);
  EXPECT_FALSE(a.centers == c.centers);
}

TEST_F(VladTest, EmptyInputGivesZeroVector) {
  VladOptions options = Small();
  const VladModel model = Train(options);
  const Eigen::VectorXf v = EncodeVlad(model, DescriptorMatrix(0, kDim));
  EXPECT_EQ(v.size(), model.OutputDim());
  EXPECT_EQ(v.norm(), 0.f);
  options.pca_dim = 10;
  const VladModel pca = Train(options);
  EXPECT_EQ(EncodeVlad(pca, DescriptorMatrix(0, kDim)).size(), 10);
  EXPECT_EQ(EncodeVlad(pca, DescriptorMatrix(0, kDim)).norm(), 0.f);
}

TEST_F(VladTest, PowerLawChangesEncoding) {
  VladOptions options = Small();
  options.power = 1.0;
  const VladModel linear = Train(options);
  VladModel root = linear;
  root.power = 0.5;
  const Eigen::VectorXf a = EncodeVlad(linear, images_[3]);
  const Eigen::VectorXf b = EncodeVlad(root, images_[3]);
  EXPECT_NEAR(b.norm(), 1.f, 1e-5);
  EXPECT_LT(a.dot(b), 0.999f);
  // Signed square root then L2 equals sign(a) sqrt(|a|) renormalised.
  Eigen::VectorXf expected =
      a.unaryExpr([](float x) { return std::copysign(std::sqrt(std::abs(x)), x); });
  expected.normalize();
  EXPECT_TRUE(b.isApprox(expected, 1e-4f));
}

TEST_F(VladTest, MaxDescriptorsUsesTheFirstRows) {
  VladOptions options = Small();
  options.max_descriptors = 60;
  const VladModel capped = Train(options);
  EXPECT_EQ(capped.max_descriptors, 60);
  VladModel all = capped;
  all.max_descriptors = 0;
  const DescriptorMatrix& m = images_[4];
  ASSERT_GT(m.rows(), 60);
  const Eigen::VectorXf a = EncodeVlad(capped, m);
  EXPECT_TRUE(a.isApprox(EncodeVlad(all, DescriptorMatrix(m.topRows(60)))));
  EXPECT_LT(a.dot(EncodeVlad(all, m)), 0.999f);  // the later rows would have changed it
  // Rows beyond the cap play no part in training either.
  std::vector<DescriptorMatrix> padded = images_;
  for (DescriptorMatrix& p : padded) {
    p.conservativeResize(p.rows() + 40, Eigen::NoChange);
    p.bottomRows(40).setConstant(1.f / std::sqrt(float(kDim)));
  }
  std::vector<const DescriptorMatrix*> train;
  for (const DescriptorMatrix& p : padded) train.push_back(&p);
  VladModel padded_model;
  std::string error;
  ASSERT_TRUE(TrainVlad(options, train, &padded_model, &error)) << error;
  EXPECT_TRUE(padded_model.centers == capped.centers);
}

TEST_F(VladTest, TrainingErrors) {
  VladModel model;
  std::string error;
  VladOptions options = Small();
  const DescriptorMatrix few = images_[0].topRows(5);
  EXPECT_FALSE(TrainVlad(options, {&few}, &model, &error));
  EXPECT_NE(error.find("clusters"), std::string::npos) << error;
  const DescriptorMatrix other_dim = DescriptorMatrix::Ones(50, kDim + 1);
  error.clear();
  EXPECT_FALSE(TrainVlad(options, {&images_[0], &other_dim}, &model, &error));
  EXPECT_NE(error.find("dimension"), std::string::npos) << error;
  options.num_clusters = 0;
  EXPECT_FALSE(TrainVlad(options, Training(), &model, &error));
  // One image: nothing for PCA to learn, the model stays raw.
  options = Small();
  options.pca_dim = 4;
  ASSERT_TRUE(TrainVlad(options, {&images_[0]}, &model, &error)) << error;
  EXPECT_EQ(model.OutputDim(), 8 * kDim);
}

TEST(VladOptionsTest, Check) {
  EXPECT_NO_THROW(VladOptions().Check());
  auto bad = [](auto mutate) {
    VladOptions o;
    mutate(&o);
    EXPECT_THROW(o.Check(), std::invalid_argument);
  };
  bad([](VladOptions* o) { o->num_clusters = 0; });
  bad([](VladOptions* o) { o->kmeans_iterations = 0; });
  bad([](VladOptions* o) { o->max_training_descriptors = o->num_clusters - 1; });
  bad([](VladOptions* o) { o->power = 0; });
  bad([](VladOptions* o) { o->power = 1.5; });
  bad([](VladOptions* o) { o->pca_dim = -1; });
  bad([](VladOptions* o) { o->max_descriptors = -1; });
  bad([](VladOptions* o) { o->whitening = 1.5; });
}

TEST_F(VladTest, DescriptorInterface) {
  const VladDescriptor descriptor(Train(Small()));
  EXPECT_EQ(descriptor.Dim(), 8 * kDim);
  EXPECT_EQ(descriptor.Name(), "vlad");
  LocalFeatures features;
  features.descriptors = images_[2];
  features.keypoints = KeypointMatrix::Zero(images_[2].rows(), 2);
  Eigen::VectorXf v;
  std::string error;
  ASSERT_TRUE(descriptor.Compute(cv::Mat(), features, &v, &error)) << error;
  EXPECT_TRUE(v.isApprox(EncodeVlad(descriptor.model(), images_[2])));
  features.descriptors = DescriptorMatrix::Ones(10, kDim + 3);
  EXPECT_FALSE(descriptor.Compute(cv::Mat(), features, &v, &error));
  EXPECT_FALSE(error.empty());
  const VladDescriptor empty{VladModel()};
  EXPECT_FALSE(empty.Compute(cv::Mat(), features, &v, &error));
}

}  // namespace
}  // namespace air_hloc
