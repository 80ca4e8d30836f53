// The evaluation sweep of the paper: for every test query, features are extracted and
// images retrieved once, the top max(k) images matched once, and every setting then runs
// Localiser::LocaliseFeatures on those kept matches (QueryMatches), the code path of the
// node and the CLI:
//   hloc k      HLoc's fixed k,
//   air k       AIR's k* <= k from the score S,
//   air_ee k    AIR with early exit,
//   air_plus k  AIR with early exit, escalation and guided matching (air_hloc_localise's
//               default).
// A grid of hand-picked (gamma_low, gamma_high) pairs runs the same way at one k, next to
// the pair in effect, for the paper's rule and the default one. The settings leave the
// map's trust model off, so that the rows measure retrieval and matching alone
// (scripts/trust_benchmark.sh measures trust). A timing pass runs the real Localise per
// setting on a subset and reports any disagreement with the sweep.
// Outputs (out_dir): runs.csv, pairs.csv, grid.csv, timing.csv, sweep_meta.csv.
#pragma once

#include <string>
#include <vector>

#include "air_hloc/dataset/seven_scenes.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map.h"

namespace air_hloc {

struct SweepOptions {
  std::vector<int> hloc_ks = {1, 2, 3, 4, 5, 10, 20, 30};  // HLoc's fixed k values
  std::vector<int> air_ks = {4, 5, 10, 20, 30};            // AIR's k values
  // Every gamma_low <= gamma_high pair from this list is evaluated at grid_k; empty: none.
  std::vector<double> grid_gammas = {0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5};
  int grid_k = 10;
  // Queries (evenly spread) timed with the real Localise per setting; -1: all.
  int timing_queries = -1;
  bool quiet = false;  // no per-query progress on stderr
  // The options every setting starts from (matcher, RANSAC, confidence, AIR's alpha, beta,
  // n and thresholds). Its AIR thresholds are used as given unless
  // base.use_calibrated_thresholds and the map has calibrated ones.
  LocaliserOptions base;
  // For sweep_meta.csv.
  std::string map_label, dataset_label;

  void Check() const;  // Throws std::invalid_argument.
};

// A test query with its ground truth.
struct SweepQuery {
  PosedImage image;
  Camera camera;
};

struct SweepSummary {
  int num_settings = 0;
  double sweep_seconds = 0, timing_seconds = 0;
  int timed_queries = 0, timing_compared = 0, timing_mismatches = 0;
};

// Writes the outputs into out_dir (which must exist). False with *error when a file cannot
// be written or the options are bad; a query whose image cannot be read counts as a failure
// of every setting (with a warning on stderr).
bool RunSweep(const SweepOptions& options, const Map& map, const std::vector<SweepQuery>& queries,
              const std::string& out_dir, SweepSummary* summary, std::string* error);

}  // namespace air_hloc
