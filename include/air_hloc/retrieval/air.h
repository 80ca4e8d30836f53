// AIR-HLoc's adaptive choice of k (the paper's section III): score the query by the mean
// cosine similarity S of its top-n retrievals, classify it, and pick k*.
#pragma once

#include <string>
#include <vector>

namespace air_hloc {

enum class RetrievalMode { kFixed, kAir };
enum class Difficulty { kEasy, kMedium, kHard };

std::string DifficultyName(Difficulty difficulty);
bool RetrievalModeFromName(const std::string& name, RetrievalMode* mode);

struct AirOptions {
  RetrievalMode mode = RetrievalMode::kAir;
  // Images retrieved (HLoc's constant k); AIR matches the top k* <= k of them.
  int k = 10;
  // S >= gamma_high: easy; gamma_low <= S < gamma_high: medium; else hard.
  double gamma_low = 0.4;
  double gamma_high = 0.6;
  // Fractions of k kept for easy and medium queries (paper: 0.5 and 0.7).
  double alpha = 0.5;
  double beta = 0.7;
  // Retrievals averaged for the score S (paper: 3).
  int n = 3;

  void Check() const;  // Throws std::invalid_argument.

  // Published presets (AIR-HLoc, table I); thresholds only, the rest unchanged.
  static AirOptions NetVladPreset();
  static AirOptions NetVladAachenPreset();
  static AirOptions EigenPlacesPreset();
};

// Looks up a preset by name: "netvlad", "netvlad_aachen", "eigenplaces". False if unknown.
bool ApplyAirPreset(const std::string& name, AirOptions* options);

struct AirDecision {
  double score = 0;  // S
  Difficulty difficulty = Difficulty::kHard;
  int k = 0;       // min(options.k, database size)
  int k_star = 0;  // images to match
};

// similarities: sorted descending (best first), over the whole database.
// S is the mean of the first min(n, size) values. In fixed mode k* = k.
// k is clamped to the database size; k* = ceil(alpha k) etc., at least 1, at most k.
AirDecision DecideK(const AirOptions& options, const std::vector<float>& sorted_similarities);

}  // namespace air_hloc
