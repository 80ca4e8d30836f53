// Calibration of AIR's thresholds (gamma_low, gamma_high) from the map alone, without any
// query ground truth. Held-out mapping images act as pseudo-queries: each is localised
// against the map with itself and its neighbours (same sequence within +-W frames, any
// image within a radius) removed from retrieval, so that it resembles a query off the
// mapping path, and its pose is scored against the stored one. For each pseudo-query we
// record the AIR score S and the outcome of matching the top k' = 1..k images; the
// thresholds are then chosen to minimise the matched pairs while easy and medium
// pseudo-queries stay as reliably localised as with all k images.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "air_hloc/localiser.h"
#include "air_hloc/map/map.h"

namespace air_hloc {

// The result of localising a pseudo-query with the top k' retrieved images.
struct PseudoQueryOutcome {
  bool localised = false;
  double position_m = std::numeric_limits<double>::infinity();
  double rotation_deg = std::numeric_limits<double>::infinity();
  int inliers = 0;
};

struct PseudoQueryObservation {
  std::string name;
  double score = 0;            // S of the filtered ranking
  std::vector<int> retrieved;  // the top-k filtered images, best first
  // outcomes[j]: matching the top j + 1 images. Fewer than k entries when the filtered
  // database is smaller than k (the last entry then stands for every larger k').
  std::vector<PseudoQueryOutcome> outcomes;
};

struct CalibrationOptions {
  // AIR's k, alpha, beta as used at query time (the paper's defaults).
  int k = 10;
  double alpha = 0.5;
  double beta = 0.7;
  // A pseudo-query counts as reliably localised within (0.25 m, 2 deg): the finest recall
  // threshold of the paper, because it is where fewer images first cost accuracy.
  double max_position_m = 0.25;
  double max_rotation_deg = 2.0;
  // Allowed increase of a class's failure rate (matching ceil(alpha k) or ceil(beta k)
  // images instead of k), as a fraction of the class: one pseudo-query in 50 absorbs
  // RANSAC-level noise without hiding a real loss (on the gallery map, 0.005 already keeps
  // nearly every query hard, 0.01-0.03 make most easy).
  double tolerance = 0.02;
  // With fewer pseudo-queries reliably localised at full k than this there is no evidence
  // about where reducing k hurts: fall back to the fallback thresholds.
  int min_reliable = 10;
  // Fallback (NetVLAD preset of the paper).
  double fallback_gamma_low = 0.4;
  double fallback_gamma_high = 0.6;

  void Check() const;  // Throws std::invalid_argument.
};

struct CalibrationResult {
  // valid is always true on success; with fallback = true the values are the fallback ones.
  CalibratedThresholds thresholds;
  bool fallback = false;
  std::string reason;  // why the fallback was used, or a one-line summary
  int k_easy = 0;      // images matched for easy queries: ceil(alpha k)
  int k_medium = 0;    // ... for medium queries: ceil(beta k)
  int num_observations = 0;
  int num_easy = 0;
  int num_medium = 0;
  int num_hard = 0;
  // Mean images matched per pseudo-query with the thresholds, and with a fixed k.
  double mean_pairs = 0;
  double full_pairs = 0;
  // Fraction of pseudo-queries reliably localised with AIR's k* and with the full k.
  double reliable_rate_air = 0;
  double reliable_rate_full = 0;
  // Failure-rate increase over the class (reduced k minus full k); 0 for an empty class.
  double easy_rate_increase = 0;
  double medium_rate_increase = 0;
};

// True when the outcome is localised within the options' accuracy.
bool IsReliable(const CalibrationOptions& options, const PseudoQueryOutcome& outcome);

// Chooses the thresholds. Candidate thresholds are the observed scores (a class boundary
// lies between two distinct scores and the threshold is the lowest score inside the
// class, so nothing below an observed pseudo-query is extrapolated into it). Among all
// (gamma_low, gamma_high) whose easy and medium classes satisfy
//   failure rate at the class's reduced k <= failure rate at full k + tolerance,
// it picks the one with the fewest matched pairs (ties: the higher thresholds).
// Documented outcomes of degenerate data:
// - every pseudo-query reliable at ceil(alpha k): all easy, gamma_low = gamma_high =
//   the lowest observed score (below it nothing was observed, so it stays hard);
// - reducing k always hurts: no easy or medium class, gamma_low = gamma_high = 1;
// - fewer than min_reliable reliable at full k (e.g. all fail): the fallback thresholds,
//   fallback = true.
// False with *error for bad options, no observations, or a non-finite score.
bool CalibrateThresholds(const CalibrationOptions& options,
                         const std::vector<PseudoQueryObservation>& observations,
                         CalibrationResult* result, std::string* error);

// Pseudo-query generation ------------------------------------------------------------

struct PseudoQueryOptions {
  // Pseudo-queries, spread evenly over the map's images (all when larger than the map).
  // A few hundred are needed to resolve failure-rate differences of a percent or two.
  int num_pseudo_queries = 200;
  // Same-sequence images within +-exclude_frames frames are removed from retrieval.
  int exclude_frames = 5;
  // Images whose camera centre lies within the radius (m) are removed too. The radius
  // cycles through the list over the pseudo-queries so that they span a range of
  // difficulties, as real queries do (the shared datasets' queries lie 0.05-2 m from the
  // nearest mapping camera, median about 0.5 m). Empty: no radius.
  std::vector<double> exclude_radii = {0.25, 0.5, 0.75, 1.0};

  void Check() const;  // Throws std::invalid_argument.
};

// Parses "seq-01/frame-000123.color.jpg" into ("seq-01", 123). False if it is not
// "<dir>/frame-<digits>...".
bool ParseFrameName(const std::string& name, std::string* sequence, int* frame);

// Indices of the pseudo-queries: min(num, N) images spread evenly, in index order.
std::vector<int> SelectPseudoQueries(const Map& map, int num);

// excluded[i] is true for the images a pseudo-query must not retrieve: itself, its
// temporal neighbours and the images within radius_m (<= 0: none).
std::vector<bool> ExcludedImages(const Map& map, int query_idx, int exclude_frames,
                                 double radius_m);

// Localises map image query_idx (its stored features and global descriptor) against the
// map with the excluded images removed from the ranking, matching the top k filtered
// images once and estimating the pose from the top k' = 1..k of them. False with *error
// for a bad index or a mask of the wrong size.
bool ObservePseudoQuery(const Localiser& localiser, int query_idx,
                        const std::vector<bool>& excluded, int k,
                        PseudoQueryObservation* observation, std::string* error);

// CSV, one row per (pseudo-query, k'): name,score,k,localised,position_m,rotation_deg,
// inliers. Written atomically.
bool WriteObservationsCsv(const std::string& path,
                          const std::vector<PseudoQueryObservation>& observations,
                          std::string* error);
// Reads what WriteObservationsCsv wrote (rows of one pseudo-query consecutive, k' = 1, 2,
// ...), so that the choice can be re-run without localising again. False with *error
// naming the file and line on malformed input.
bool ReadObservationsCsv(const std::string& path, std::vector<PseudoQueryObservation>* observations,
                         std::string* error);

}  // namespace air_hloc
