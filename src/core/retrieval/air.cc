#include "air_hloc/retrieval/air.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace air_hloc {
namespace {

// Similarities are floats: 0.9f is 0.89999998 in double. Compare against the thresholds
// with a tolerance of a few float ulps so that S "equal to gamma" counts as reaching it.
constexpr double kScoreTolerance = 1e-6;

// ceil(f * k) that returns exactly f*k when it is an integer up to rounding error
// (0.7 * 10 = 7.000000000000001 must give 7, not 8).
int CeilFraction(double fraction, int k) {
  const double x = fraction * k;
  const double nearest = std::round(x);
  if (std::abs(x - nearest) <= 1e-9 * std::max(1.0, std::abs(x))) return int(nearest);
  return int(std::ceil(x));
}

}  // namespace

std::string DifficultyName(Difficulty difficulty) {
  switch (difficulty) {
    case Difficulty::kEasy:
      return "easy";
    case Difficulty::kMedium:
      return "medium";
    case Difficulty::kHard:
      return "hard";
  }
  return "unknown";
}

bool RetrievalModeFromName(const std::string& name, RetrievalMode* mode) {
  if (name == "fixed") {
    *mode = RetrievalMode::kFixed;
  } else if (name == "air") {
    *mode = RetrievalMode::kAir;
  } else {
    return false;
  }
  return true;
}

void AirOptions::Check() const {
  if (k < 1) throw std::invalid_argument("AirOptions: k must be >= 1");
  if (n < 1) throw std::invalid_argument("AirOptions: n must be >= 1");
  if (!(gamma_low >= -1 && gamma_low <= 1) || !(gamma_high >= -1 && gamma_high <= 1)) {
    throw std::invalid_argument("AirOptions: gamma_low and gamma_high must be in [-1, 1]");
  }
  if (gamma_low > gamma_high) {
    throw std::invalid_argument("AirOptions: gamma_low must be <= gamma_high");
  }
  if (!(alpha > 0 && alpha <= 1) || !(beta > 0 && beta <= 1)) {
    throw std::invalid_argument("AirOptions: alpha and beta must be in (0, 1]");
  }
  if (alpha > beta) throw std::invalid_argument("AirOptions: alpha must be <= beta");
}

AirOptions AirOptions::NetVladPreset() {
  AirOptions options;
  options.gamma_low = 0.4;
  options.gamma_high = 0.6;
  return options;
}

AirOptions AirOptions::NetVladAachenPreset() {
  AirOptions options;
  options.gamma_low = 0.3;
  options.gamma_high = 0.5;
  return options;
}

AirOptions AirOptions::EigenPlacesPreset() {
  AirOptions options;
  options.gamma_low = 0.7;
  options.gamma_high = 0.9;
  return options;
}

bool ApplyAirPreset(const std::string& name, AirOptions* options) {
  AirOptions preset;
  if (name == "netvlad") {
    preset = AirOptions::NetVladPreset();
  } else if (name == "netvlad_aachen") {
    preset = AirOptions::NetVladAachenPreset();
  } else if (name == "eigenplaces") {
    preset = AirOptions::EigenPlacesPreset();
  } else {
    return false;
  }
  options->gamma_low = preset.gamma_low;
  options->gamma_high = preset.gamma_high;
  return true;
}

AirDecision DecideK(const AirOptions& options, const std::vector<float>& sorted_similarities) {
  AirDecision decision;
  const int size = int(sorted_similarities.size());
  decision.k = std::min(options.k, size);
  if (size == 0) return decision;  // nothing to match: hard, k = k* = 0

  const int n = std::min(options.n, size);
  double sum = 0;
  for (int i = 0; i < n; ++i) sum += sorted_similarities[i];
  decision.score = sum / n;

  if (decision.score >= options.gamma_high - kScoreTolerance) {
    decision.difficulty = Difficulty::kEasy;
  } else if (decision.score >= options.gamma_low - kScoreTolerance) {
    decision.difficulty = Difficulty::kMedium;
  } else {
    decision.difficulty = Difficulty::kHard;
  }

  int k_star = decision.k;
  if (options.mode == RetrievalMode::kAir) {
    if (decision.difficulty == Difficulty::kEasy) k_star = CeilFraction(options.alpha, decision.k);
    if (decision.difficulty == Difficulty::kMedium) k_star = CeilFraction(options.beta, decision.k);
  }
  decision.k_star = std::clamp(k_star, 1, decision.k);
  return decision;
}

}  // namespace air_hloc
