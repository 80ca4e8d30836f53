#include "air_hloc/retrieval/vlad.h"

#include <cblas.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

namespace air_hloc {
namespace {

using RowMatrixXf = DescriptorMatrix;

// Uniform double in [0, 1) from the generator's bits: portable, unlike std distributions.
double Uniform01(std::mt19937_64* rng) { return double((*rng)() >> 11) * 0x1.0p-53; }

// The first `rows` rows of a row-major matrix, without a copy.
using ConstRows = Eigen::Map<const RowMatrixXf>;
ConstRows TopRows(const RowMatrixXf& m, Eigen::Index rows) {
  return ConstRows(m.data(), rows, m.cols());
}

// C = A * B^T for row-major A (n x d), B (m x d).
void MultiplyTransposed(const ConstRows& a, const RowMatrixXf& b, RowMatrixXf* c) {
  c->resize(a.rows(), b.rows());
  if (a.rows() == 0 || b.rows() == 0) return;
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(a.rows()), int(b.rows()), int(a.cols()),
              1.f, a.data(), int(a.cols()), b.data(), int(b.cols()), 0.f, c->data(), int(b.rows()));
}

// Nearest centre per row: argmax of x.c - |c|^2/2 (the |x|^2 term is common).
void Assign(const ConstRows& x, const RowMatrixXf& centers, std::vector<int>* assignment,
            std::vector<float>* sq_distance = nullptr) {
  RowMatrixXf dots;
  MultiplyTransposed(x, centers, &dots);
  const Eigen::VectorXf half_norm = 0.5f * centers.rowwise().squaredNorm();
  assignment->resize(x.rows());
  if (sq_distance) sq_distance->resize(x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    int best = 0;
    float best_score = -std::numeric_limits<float>::infinity();
    for (Eigen::Index k = 0; k < centers.rows(); ++k) {
      const float score = dots(i, k) - half_norm[k];
      if (score > best_score) {
        best_score = score;
        best = int(k);
      }
    }
    (*assignment)[i] = best;
    if (sq_distance) {
      (*sq_distance)[i] = std::max(0.f, x.row(i).squaredNorm() - 2.f * best_score);
    }
  }
}

// k-means++ seeding (Arthur & Vassilvitskii 2007), deterministic for the generator state.
void SeedKMeansPlusPlus(const RowMatrixXf& x, int k, std::mt19937_64* rng, RowMatrixXf* centers) {
  const Eigen::Index n = x.rows();
  centers->resize(k, x.cols());
  const Eigen::VectorXf sq_norm = x.rowwise().squaredNorm();
  Eigen::Index chosen = Eigen::Index(Uniform01(rng) * n);
  centers->row(0) = x.row(chosen);
  Eigen::VectorXf d2 =
      (sq_norm.array() + sq_norm[chosen] - 2.f * (x * x.row(chosen).transpose()).array())
          .max(0.f)
          .matrix();
  for (int c = 1; c < k; ++c) {
    const double total = d2.cast<double>().sum();
    if (total > 0) {
      const double target = Uniform01(rng) * total;
      double acc = 0;
      chosen = n - 1;
      for (Eigen::Index i = 0; i < n; ++i) {
        acc += d2[i];
        if (acc > target && d2[i] > 0) {
          chosen = i;
          break;
        }
      }
    } else {
      chosen = Eigen::Index(Uniform01(rng) * n);  // all points coincide with centres
    }
    centers->row(c) = x.row(chosen);
    const Eigen::VectorXf dc =
        (sq_norm.array() + sq_norm[chosen] - 2.f * (x * x.row(chosen).transpose()).array())
            .max(0.f)
            .matrix();
    d2 = d2.cwiseMin(dc);
  }
}

void KMeans(const RowMatrixXf& x, int k, int iterations, std::mt19937_64* rng,
            RowMatrixXf* centers) {
  SeedKMeansPlusPlus(x, k, rng, centers);
  std::vector<int> assignment, previous;
  std::vector<float> sq_distance;
  for (int it = 0; it < iterations; ++it) {
    Assign(TopRows(x, x.rows()), *centers, &assignment, &sq_distance);
    if (assignment == previous) break;
    RowMatrixXf sums = RowMatrixXf::Zero(k, x.cols());
    std::vector<int> counts(k, 0);
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      sums.row(assignment[i]) += x.row(i);
      ++counts[assignment[i]];
    }
    // Empty clusters take the points currently worst served, farthest first.
    std::vector<Eigen::Index> by_distance;
    for (int c = 0; c < k; ++c) {
      if (counts[c] > 0) {
        centers->row(c) = sums.row(c) / float(counts[c]);
        continue;
      }
      if (by_distance.empty()) {
        by_distance.resize(x.rows());
        std::iota(by_distance.begin(), by_distance.end(), 0);
        std::stable_sort(
            by_distance.begin(), by_distance.end(),
            [&](Eigen::Index a, Eigen::Index b) { return sq_distance[a] > sq_distance[b]; });
        std::reverse(by_distance.begin(), by_distance.end());  // pop from the back
      }
      centers->row(c) = x.row(by_distance.back());
      by_distance.pop_back();
    }
    previous.swap(assignment);
  }
}

// The rows VLAD aggregates: the first max_descriptors (strongest first).
Eigen::Index UsedRows(int max_descriptors, const DescriptorMatrix& descriptors) {
  if (max_descriptors <= 0) return descriptors.rows();
  return std::min<Eigen::Index>(max_descriptors, descriptors.rows());
}

// Raw VLAD: per-cluster residual sums, intra-normalised, signed power-law, L2.
// Only the first model.max_descriptors descriptors are used.
Eigen::VectorXf EncodeRaw(const VladModel& model, const DescriptorMatrix& all_descriptors) {
  const ConstRows descriptors =
      TopRows(all_descriptors, UsedRows(model.max_descriptors, all_descriptors));
  const int k = int(model.centers.rows());
  const int d = int(model.centers.cols());
  Eigen::VectorXf vlad = Eigen::VectorXf::Zero(Eigen::Index(k) * d);
  if (descriptors.rows() == 0) return vlad;
  std::vector<int> assignment;
  Assign(descriptors, model.centers, &assignment);
  // Sum of residuals = sum of members - count * centre.
  std::vector<int> counts(k, 0);
  for (Eigen::Index i = 0; i < descriptors.rows(); ++i) {
    vlad.segment(Eigen::Index(assignment[i]) * d, d) += descriptors.row(i).transpose();
    ++counts[assignment[i]];
  }
  for (int c = 0; c < k; ++c) {
    if (counts[c] == 0) continue;
    auto block = vlad.segment(Eigen::Index(c) * d, d);
    block -= float(counts[c]) * model.centers.row(c).transpose();
    // Intra-normalisation stops bursty words (repeated texture) dominating.
    const float norm = block.norm();
    if (norm > 0) block /= norm;
  }
  if (model.power != 1.0) {
    const float p = float(model.power);
    vlad = vlad.unaryExpr([p](float v) { return std::copysign(std::pow(std::abs(v), p), v); });
  }
  const float norm = vlad.norm();
  if (norm > 0) vlad /= norm;
  return vlad;
}

// PCA over the training images' VLADs. Images << K*D, so it uses the Gram matrix:
// X = U S V^T, principal axes V = X^T U S^-1, variances S^2 / (n - 1). With fewer than two
// images or no variance there is nothing to learn and the model stays raw (no projection).
bool LearnPca(const VladOptions& options, const std::vector<const DescriptorMatrix*>& descriptors,
              VladModel* model, std::string* error) {
  RowMatrixXf x(descriptors.size(), model->centers.size());
  Eigen::Index n = 0;
  for (const DescriptorMatrix* m : descriptors) {
    if (m->rows() == 0) continue;
    x.row(n++) = EncodeRaw(*model, *m).transpose();
  }
  if (n < 2) return true;
  x.conservativeResize(n, Eigen::NoChange);
  const Eigen::VectorXf mean = x.colwise().mean().transpose();
  x.rowwise() -= mean.transpose();
  RowMatrixXf gram;
  MultiplyTransposed(TopRows(x, x.rows()), x, &gram);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram.cast<double>());
  if (eig.info() != Eigen::Success) {
    if (error) *error = "TrainVlad: PCA eigen-decomposition failed";
    return false;
  }
  // Ascending eigenvalues; keep the largest, skipping numerically null ones.
  const Eigen::VectorXd& values = eig.eigenvalues();
  const double largest = values[n - 1];
  int keep = 0;
  while (keep < std::min<Eigen::Index>(options.pca_dim, n - 1) &&
         values[n - 1 - keep] > 1e-9 * largest) {
    ++keep;
  }
  if (keep == 0) return true;
  model->pca_mean = mean;
  model->pca_projection.resize(keep, x.cols());
  for (int p = 0; p < keep; ++p) {
    const double lambda = values[n - 1 - p];
    // Unit axis v = X^T u / sqrt(lambda), scaled by sigma^-w with sigma^2 = lambda / (n-1);
    // the common factor (n-1)^(w/2) is dropped (outputs are L2-normalised).
    const Eigen::VectorXf u = eig.eigenvectors().col(n - 1 - p).cast<float>();
    const double scale = std::pow(lambda, -0.5 * (1.0 + options.whitening));
    model->pca_projection.row(p) = (x.transpose() * u).transpose() * float(scale);
  }
  return true;
}

}  // namespace

void VladOptions::Check() const {
  if (num_clusters < 1) throw std::invalid_argument("VladOptions: num_clusters must be >= 1");
  if (kmeans_iterations < 1) {
    throw std::invalid_argument("VladOptions: kmeans_iterations must be >= 1");
  }
  if (max_training_descriptors < num_clusters) {
    throw std::invalid_argument("VladOptions: max_training_descriptors must be >= num_clusters");
  }
  if (!(power > 0 && power <= 1))
    throw std::invalid_argument("VladOptions: power must be in (0, 1]");
  if (pca_dim < 0) throw std::invalid_argument("VladOptions: pca_dim must be >= 0");
  if (!(whitening >= 0 && whitening <= 1)) {
    throw std::invalid_argument("VladOptions: whitening must be in [0, 1]");
  }
  if (max_descriptors < 0) {
    throw std::invalid_argument("VladOptions: max_descriptors must be >= 0 (0: all)");
  }
}

int VladModel::OutputDim() const {
  if (pca_projection.rows() > 0) return int(pca_projection.rows());
  return int(centers.rows() * centers.cols());
}

bool TrainVlad(const VladOptions& options, const std::vector<const DescriptorMatrix*>& descriptors,
               VladModel* model, std::string* error) {
  auto fail = [&](const std::string& message) {
    if (error) *error = "TrainVlad: " + message;
    return false;
  };
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    return fail(e.what());
  }
  Eigen::Index total = 0;
  Eigen::Index dim = -1;
  for (size_t i = 0; i < descriptors.size(); ++i) {
    const DescriptorMatrix* m = descriptors[i];
    if (m == nullptr) return fail("descriptor matrix " + std::to_string(i) + " is null");
    if (m->rows() == 0) continue;
    if (dim < 0) dim = m->cols();
    if (m->cols() != dim) {
      return fail("image " + std::to_string(i) + " has descriptor dimension " +
                  std::to_string(m->cols()) + ", expected " + std::to_string(dim));
    }
    total += UsedRows(options.max_descriptors, *m);
  }
  if (total < options.num_clusters) {
    return fail("only " + std::to_string(total) + " descriptors for " +
                std::to_string(options.num_clusters) + " clusters");
  }

  // Uniform sample without replacement (partial Fisher-Yates), then in storage order.
  std::mt19937_64 rng(options.seed);
  const Eigen::Index sample_size = std::min<Eigen::Index>(total, options.max_training_descriptors);
  std::vector<int64_t> ids(total);
  std::iota(ids.begin(), ids.end(), 0);
  if (sample_size < total) {
    for (Eigen::Index i = 0; i < sample_size; ++i) {
      const Eigen::Index j = i + Eigen::Index(Uniform01(&rng) * double(total - i));
      std::swap(ids[i], ids[j]);
    }
    ids.resize(sample_size);
    std::sort(ids.begin(), ids.end());
  }
  RowMatrixXf sample(sample_size, dim);
  {
    size_t image = 0;
    int64_t image_start = 0;
    for (Eigen::Index s = 0; s < sample_size; ++s) {
      while (ids[s] >= image_start + UsedRows(options.max_descriptors, *descriptors[image])) {
        image_start += UsedRows(options.max_descriptors, *descriptors[image]);
        ++image;
      }
      sample.row(s) = descriptors[image]->row(ids[s] - image_start);
    }
  }

  VladModel result;
  result.power = options.power;
  result.max_descriptors = options.max_descriptors;
  KMeans(sample, options.num_clusters, options.kmeans_iterations, &rng, &result.centers);

  if (options.pca_dim > 0 && !LearnPca(options, descriptors, &result, error)) return false;
  *model = std::move(result);
  return true;
}

Eigen::VectorXf EncodeVlad(const VladModel& model, const DescriptorMatrix& descriptors) {
  if (descriptors.rows() == 0 || model.centers.rows() == 0) {
    return Eigen::VectorXf::Zero(model.OutputDim());
  }
  Eigen::VectorXf vlad = EncodeRaw(model, descriptors);
  if (model.pca_projection.rows() == 0) return vlad;
  Eigen::VectorXf out = model.pca_projection * (vlad - model.pca_mean);
  const float norm = out.norm();
  if (norm > 0) out /= norm;
  return out;
}

bool VladDescriptor::Compute(const cv::Mat& image, const LocalFeatures& features,
                             Eigen::VectorXf* descriptor, std::string* error) const {
  if (model_.centers.rows() == 0) {
    if (error) *error = "VladDescriptor::Compute: the VLAD model has no codebook";
    return false;
  }
  if (features.descriptors.rows() > 0 && features.descriptors.cols() != model_.centers.cols()) {
    if (error) {
      *error = "VladDescriptor::Compute: descriptor dimension " +
               std::to_string(features.descriptors.cols()) + " != codebook dimension " +
               std::to_string(model_.centers.cols());
    }
    return false;
  }
  *descriptor = EncodeVlad(model_, features.descriptors);
  return true;
}

}  // namespace air_hloc
