// VLAD over RootSIFT with a codebook learned from the mapping images
// (Jegou et al. 2010; intra-normalisation from Arandjelovic & Zisserman 2013).
#pragma once

#include <vector>

#include "air_hloc/retrieval/global_descriptor.h"

namespace air_hloc {

struct VladOptions {
  // Visual words in the codebook. 128 beat 64 on the street set (top-1 retrieval 0.93 vs
  // 0.88-0.92); 256 was no better at twice the cost.
  int num_clusters = 128;
  // k-means iterations and sample cap (descriptors drawn from the mapping images).
  int kmeans_iterations = 25;
  int max_training_descriptors = 200000;
  // Power-law (signed square root) exponent; 1 disables it.
  double power = 0.5;
  // Output dimension after PCA (learned from the mapping images' VLADs, clamped to their
  // number - 1; skipped with fewer than 2 images); 0 keeps the raw K*D VLAD. 128 matched or
  // beat the raw 16384-d VLAD and spreads the similarities (top-1 ~0.6 instead of ~0.2),
  // which gives AIR's score S a usable range.
  int pca_dim = 128;
  // PCA axis p is scaled by sigma_p^-whitening: 1 is full whitening, 0 plain PCA (rotation
  // and truncation only). Full whitening from a few hundred mapping images amplifies noise
  // in the weak axes: top-10 precision fell from 0.89 to 0.56-0.79 (gallery).
  double whitening = 0.0;
  // Descriptors per image that VLAD aggregates: the first (strongest; SiftExtractor sorts
  // by response) this many, 0 = all. Weak SIFT features on low-texture surfaces and noise
  // blur the aggregate: top-10 precision 0.70 -> 0.86 (gallery), 0.71 -> 0.74 (street).
  int max_descriptors = 500;
  uint64_t seed = 0;

  void Check() const;
};

// The learned part of VLAD, stored in the map.
struct VladModel {
  DescriptorMatrix centers;         // K x D.
  Eigen::VectorXf pca_mean;         // empty when no PCA.
  DescriptorMatrix pca_projection;  // P x (K*D), rows already scaled for whitening.
  double power = 0.5;
  // First descriptors of an image that are encoded (VladOptions::max_descriptors); 0 = all.
  // Must be the same for the map and its queries, so it is part of the model.
  int max_descriptors = 500;

  int OutputDim() const;
};

// Learns the codebook (and PCA-whitening if requested) from mapping descriptors, one
// matrix per image (rows strongest first).
bool TrainVlad(const VladOptions& options, const std::vector<const DescriptorMatrix*>& descriptors,
               VladModel* model, std::string* error);

// Encodes one image's local descriptors; output is unit L2 (zero vector if no input).
Eigen::VectorXf EncodeVlad(const VladModel& model, const DescriptorMatrix& descriptors);

class VladDescriptor : public GlobalDescriptor {
 public:
  explicit VladDescriptor(VladModel model) : model_(std::move(model)) {}
  bool Compute(const cv::Mat& image, const LocalFeatures& features, Eigen::VectorXf* descriptor,
               std::string* error) const override;
  int Dim() const override { return model_.OutputDim(); }
  std::string Name() const override { return "vlad"; }
  const VladModel& model() const { return model_; }

 private:
  VladModel model_;
};

}  // namespace air_hloc
