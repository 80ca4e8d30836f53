#include "air_hloc/eval/sweep.h"

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

#include "air_hloc/eval/csv_table.h"
#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"

namespace air_hloc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Int(int v) { return std::to_string(v); }

// One setting: hloc is plain HLoc; air is the paper's rule; air_ee adds early exit;
// air_plus adds escalation and guided matching too (air_hloc_localise's default).
struct Setting {
  std::string method;  // hloc, air, air_ee, air_plus
  int k = 0;
  double gamma_low = 0, gamma_high = 0;  // the grid's thresholds
  std::unique_ptr<Localiser> localiser;
};

Setting MakeSetting(const Map& map, const LocaliserOptions& base, const AirOptions& air,
                    const std::string& method, int k) {
  LocaliserOptions o = base;
  o.air = air;
  o.air.k = k;
  o.air.mode = method == "hloc" ? RetrievalMode::kFixed : RetrievalMode::kAir;
  o.use_calibrated_thresholds = false;  // air already holds the thresholds in effect
  o.early_exit.enabled = method == "air_ee" || method == "air_plus";
  o.escalate_on_failure = method == "air_plus";
  o.escalate_unverified = method == "air_plus";
  o.guided.enabled = method == "air_plus";
  o.trust.use_map_model = false;
  Setting s;
  s.method = method;
  s.k = k;
  s.gamma_low = air.gamma_low;
  s.gamma_high = air.gamma_high;
  s.localiser = std::make_unique<Localiser>(map, o);
  return s;
}

std::vector<Setting> MakeSettings(const SweepOptions& options, const Map& map,
                                  const AirOptions& air) {
  std::vector<Setting> settings;
  for (int k : options.hloc_ks) settings.push_back(MakeSetting(map, options.base, air, "hloc", k));
  for (const char* method : {"air", "air_ee", "air_plus"}) {
    for (int k : options.air_ks) settings.push_back(MakeSetting(map, options.base, air, method, k));
  }
  return settings;
}

// Every gamma_low <= gamma_high from the list, for the paper's rule and for the default
// one, after the thresholds in effect (calibrated or given).
std::vector<Setting> MakeGrid(const SweepOptions& options, const Map& map, const AirOptions& air) {
  std::vector<Setting> grid;
  if (options.grid_gammas.empty()) return grid;
  std::vector<double> gammas = options.grid_gammas;
  std::sort(gammas.begin(), gammas.end());
  for (const char* method : {"air", "air_plus"}) {
    std::vector<std::pair<double, double>> pairs = {{air.gamma_low, air.gamma_high}};
    for (size_t i = 0; i < gammas.size(); ++i)
      for (size_t j = i; j < gammas.size(); ++j) pairs.emplace_back(gammas[i], gammas[j]);
    for (const auto& [low, high] : pairs) {
      AirOptions a = air;
      a.gamma_low = low;
      a.gamma_high = high;
      grid.push_back(MakeSetting(map, options.base, a, method, options.grid_k));
    }
  }
  return grid;
}

// A query's features, its ranking and its kept matches with the top images.
struct PreparedQuery {
  LocalFeatures features;
  Eigen::VectorXf global;
  std::vector<RetrievalHit> hits;
  QueryMatches matches;
  std::vector<double> match_ms;  // per kept pair
  AirDecision class_decision;    // under the thresholds in effect, for the difficulty column
};

bool PrepareQuery(const Localiser& localiser, const AirOptions& air, const SweepQuery& q, int max_k,
                  PreparedQuery* p, std::string* error) {
  const cv::Mat image = cv::imread(q.image.image_path, cv::IMREAD_COLOR);
  if (image.empty()) {
    *error = "cannot read image " + q.image.image_path;
    return false;
  }
  if (image.cols != q.camera.width || image.rows != q.camera.height) {
    *error = "image size does not match the camera";
    return false;
  }
  if (!localiser.ExtractQuery(image, &p->features, &p->global, error)) return false;
  p->hits = localiser.Retrieve(p->global);
  p->class_decision = DecideK(air, Similarities(p->hits));
  if (p->features.size() < localiser.options().confidence.min_inliers) return true;
  // Each of the top images matched once, one at a time so that each pair is timed.
  const int num_pairs = std::min<int>(max_k, static_cast<int>(p->hits.size()));
  std::vector<int> ranked;
  for (int r = 0; r < num_pairs; ++r) ranked.push_back(p->hits[r].image_idx);
  for (int r = 0; r < num_pairs; ++r) {
    Timer t;
    localiser.Match(p->features, ranked, r + 1, &p->matches);
    p->match_ms.push_back(t.ElapsedMs());
  }
  return true;
}

void AddPairRows(const Map& map, const Localiser& localiser, const SweepQuery& q,
                 const PreparedQuery& p, CsvTable* table) {
  const Rigid3d& gt = q.image.cam_from_world;
  const int num_keypoints = p.features.size();
  for (size_t r = 0; r < p.matches.pairs().size(); ++r) {
    const PairMatches& pair = p.matches.pairs()[r];
    const MapImage& db = map.images[pair.image_idx];
    int num_2d3d = 0;
    const int gt_inliers = CountAgreeing(map, p.features, q.camera, pair, gt,
                                         localiser.options().ransac.max_error, &num_2d3d);
    const double dist = (ProjectionCenter(db.cam_from_world) - ProjectionCenter(gt)).norm();
    const int m = static_cast<int>(pair.matches.size());
    table->AddRow({CsvQuote(q.image.name), Int(static_cast<int>(r) + 1), CsvQuote(db.name),
                   FormatNumber(p.hits[r].similarity), Int(m), Int(num_keypoints),
                   FormatNumber(num_keypoints > 0 ? static_cast<double>(m) / num_keypoints : 0),
                   Int(num_2d3d), Int(gt_inliers), FormatNumber(dist),
                   FormatNumber(p.match_ms[r])});
  }
}

// What the sweep found for one (query, setting), to compare with the real Localise.
struct Emulated {
  int k_star = 0;
  int pairs_matched = 0;
  bool success = false;
  Rigid3d cam_from_world;
};

// One setting on the kept matches; *ms gets the matching time it would have spent.
LocaliseResult RunSetting(const Setting& s, const SweepQuery& q, PreparedQuery* p, double* ms) {
  LocaliseResult r;
  s.localiser->LocaliseFeatures(p->features, p->global, q.camera, LocaliseOverrides(), &r, nullptr,
                                &p->matches);
  *ms = r.times.matching_ms;  // guided matching; kept pairs cost nothing here
  for (int i = 0; i < r.pairs_matched; ++i) *ms += p->match_ms[i];
  return r;
}

double PositionError(const Rigid3d& gt, const LocaliseResult& r) {
  return r.localised() ? PositionErrorMeters(gt, r.pose.cam_from_world) : kInf;
}
double RotationError(const Rigid3d& gt, const LocaliseResult& r) {
  return r.localised() ? RotationErrorDegrees(gt, r.pose.cam_from_world) : kInf;
}

struct Tables {
  CsvTable runs{
      "query,condition,method,k,k_star,pairs_matched,success,ate_m,are_deg,score,difficulty,"
      "inliers,correspondences,distance_to_map_m,emulated_matching_ms"};
  CsvTable pairs{
      "query,rank,image,similarity,num_matches,num_query_keypoints,match_ratio,num_2d3d,"
      "gt_inliers,image_distance_m,match_ms"};
  CsvTable grid{"query,method,gamma_low,gamma_high,k,k_star,pairs_matched,success,ate_m,are_deg"};
};

void AddRunRow(const SweepQuery& q, const Setting& s, const LocaliseResult& r,
               const PreparedQuery& p, double ms, CsvTable* runs) {
  const Rigid3d& gt = q.image.cam_from_world;
  runs->AddRow({CsvQuote(q.image.name), CsvQuote(q.image.condition), s.method, Int(s.k),
                Int(r.k_star), Int(r.pairs_matched), r.localised() ? "1" : "0",
                FormatNumber(PositionError(gt, r)), FormatNumber(RotationError(gt, r)),
                FormatNumber(r.score), DifficultyName(p.class_decision.difficulty),
                Int(r.pose.num_inliers), Int(r.pose.num_correspondences),
                FormatNumber(q.image.distance_to_map_m), FormatNumber(ms)});
}

void AddGridRow(const SweepQuery& q, const Setting& g, const LocaliseResult& r, CsvTable* grid) {
  const Rigid3d& gt = q.image.cam_from_world;
  grid->AddRow({CsvQuote(q.image.name), g.method, FormatNumber(g.gamma_low),
                FormatNumber(g.gamma_high), Int(r.k), Int(r.k_star), Int(r.pairs_matched),
                r.localised() ? "1" : "0", FormatNumber(PositionError(gt, r)),
                FormatNumber(RotationError(gt, r))});
}

// A query that could not be read or extracted fails every setting.
void AddFailedRows(const SweepQuery& q, const std::vector<Setting>& settings, CsvTable* runs) {
  for (const Setting& s : settings) {
    runs->AddRow({CsvQuote(q.image.name), CsvQuote(q.image.condition), s.method, Int(s.k), "0", "0",
                  "0", "inf", "inf", "0", "hard", "0", "0", FormatNumber(q.image.distance_to_map_m),
                  "0"});
  }
}

// The real Localise per setting on an evenly spread subset of the queries.
void RunTimingPass(const SweepOptions& options, const std::vector<SweepQuery>& queries,
                   const std::vector<Setting>& settings,
                   const std::map<std::pair<int, int>, Emulated>& emulated, CsvTable* timing,
                   SweepSummary* summary) {
  const int num_queries = static_cast<int>(queries.size());
  const int num_timed =
      options.timing_queries < 0 ? num_queries : std::min<int>(options.timing_queries, num_queries);
  summary->timed_queries = num_timed;
  for (int t = 0; t < num_timed; ++t) {
    const int qi =
        static_cast<int>((static_cast<long>(2 * t + 1) * num_queries) / (2L * num_timed));
    const SweepQuery& q = queries[qi];
    const cv::Mat image = cv::imread(q.image.image_path, cv::IMREAD_COLOR);
    if (image.empty()) continue;
    for (size_t si = 0; si < settings.size(); ++si) {
      const Setting& s = settings[si];
      LocaliseResult r;
      if (!s.localiser->Localise(image, q.camera, &r)) continue;
      const Emulated& e = emulated.at({qi, static_cast<int>(si)});
      // Same decision, same pairs, same outcome and (up to float noise) the same pose.
      bool agrees =
          e.k_star == r.k_star && e.pairs_matched == r.pairs_matched && e.success == r.localised();
      if (agrees && r.localised())
        agrees = PositionErrorMeters(e.cam_from_world, r.pose.cam_from_world) < 1e-6;
      ++summary->timing_compared;
      if (!agrees) {
        ++summary->timing_mismatches;
        std::fprintf(stderr,
                     "air_hloc_sweep: warning: %s %s k=%d: Localise gives k*=%d pairs=%d "
                     "success=%d, the sweep k*=%d pairs=%d success=%d\n",
                     q.image.name.c_str(), s.method.c_str(), s.k, r.k_star, r.pairs_matched,
                     r.localised(), e.k_star, e.pairs_matched, e.success);
      }
      timing->AddRow({CsvQuote(q.image.name), s.method, Int(s.k), Int(r.k_star),
                      Int(r.pairs_matched), r.localised() ? "1" : "0",
                      FormatNumber(r.times.features_ms), FormatNumber(r.times.retrieval_ms),
                      FormatNumber(r.times.matching_ms), FormatNumber(r.times.pose_ms),
                      FormatNumber(r.times.total_ms()), agrees ? "1" : "0"});
    }
    if (!options.quiet)
      std::fprintf(stderr, "timing [%d/%d] %s\n", t + 1, num_timed, q.image.name.c_str());
  }
}

std::string JoinInts(const std::vector<int>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ";" : "") + std::to_string(v[i]);
  return s;
}

std::string MetaText(const SweepOptions& options, const Map& map, size_t num_queries,
                     const AirOptions& air, bool calibrated, const SweepSummary& summary) {
  const LocaliserOptions& base = options.base;
  CsvTable meta("key,value");
  auto add = [&](const std::string& key, const std::string& value) { meta.AddRow({key, value}); };
  add("map", CsvQuote(options.map_label));
  add("dataset", CsvQuote(options.dataset_label));
  add("map_images", Int(map.NumImages()));
  add("queries", std::to_string(num_queries));
  add("gamma_low", FormatNumber(air.gamma_low));
  add("gamma_high", FormatNumber(air.gamma_high));
  add("thresholds", calibrated                        ? "calibrated"
                    : !base.use_calibrated_thresholds ? "given"
                                                      : "default");
  add("alpha", FormatNumber(air.alpha));
  add("beta", FormatNumber(air.beta));
  add("n", Int(air.n));
  add("hloc_ks", JoinInts(options.hloc_ks));
  add("air_ks", JoinInts(options.air_ks));
  add("min_inliers", Int(base.confidence.min_inliers));
  add("early_exit_min_inliers", Int(base.early_exit.min_inliers));
  add("early_exit_min_next_inlier_ratio", FormatNumber(base.early_exit.min_next_inlier_ratio));
  add("early_exit_min_next_agreeing", Int(base.early_exit.min_next_agreeing));
  add("early_exit_batch_size", Int(base.early_exit.batch_size));
  add("threads", Int(base.num_threads));
  add("timing_queries", Int(summary.timed_queries));
  add("timing_compared", Int(summary.timing_compared));
  add("timing_mismatches", Int(summary.timing_mismatches));
  add("sweep_seconds", FormatNumber(summary.sweep_seconds));
  add("timing_seconds", FormatNumber(summary.timing_seconds));
  return meta.text();
}

bool WriteOutputs(const std::string& out_dir,
                  const std::vector<std::pair<const char*, std::string>>& files,
                  std::string* error) {
  for (const auto& [name, text] : files) {
    if (!WriteFileAtomically(JoinPath(out_dir, name), text, error)) return false;
  }
  return true;
}

}  // namespace

void SweepOptions::Check() const {
  if (hloc_ks.empty() || air_ks.empty()) throw std::invalid_argument("SweepOptions: empty k list");
  for (int k : hloc_ks)
    if (k < 1) throw std::invalid_argument("SweepOptions: every k must be >= 1");
  for (int k : air_ks)
    if (k < 1) throw std::invalid_argument("SweepOptions: every k must be >= 1");
  if (grid_k < 1) throw std::invalid_argument("SweepOptions: grid_k must be >= 1");
  if (timing_queries < -1)
    throw std::invalid_argument("SweepOptions: timing_queries must be >= -1");
  base.Check();
}

bool RunSweep(const SweepOptions& options, const Map& map, const std::vector<SweepQuery>& queries,
              const std::string& out_dir, SweepSummary* summary, std::string* error) {
  *summary = SweepSummary();
  // Bad options, or a map whose backends the query side cannot build, fail with a message.
  std::unique_ptr<Localiser> base;
  std::vector<Setting> settings, grid;
  try {
    options.Check();
    base = std::make_unique<Localiser>(map, options.base);
    settings = MakeSettings(options, map, base->effective_air());
    grid = MakeGrid(options, map, base->effective_air());
  } catch (const std::invalid_argument& e) {
    *error = e.what();
    return false;
  }
  const Localiser& localiser = *base;
  const AirOptions air = localiser.effective_air();
  const bool calibrated = options.base.use_calibrated_thresholds && map.calibrated.valid;
  const int max_k = std::max(*std::max_element(options.hloc_ks.begin(), options.hloc_ks.end()),
                             *std::max_element(options.air_ks.begin(), options.air_ks.end()));
  if (!options.quiet) {
    std::fprintf(stderr,
                 "map: %d images; %zu queries; gamma=(%.4f, %.4f)%s alpha=%.2f beta=%.2f n=%d; "
                 "matching the top %d per query\n",
                 map.NumImages(), queries.size(), air.gamma_low, air.gamma_high,
                 calibrated ? " (calibrated)" : "", air.alpha, air.beta, air.n, max_k);
  }
  summary->num_settings = static_cast<int>(settings.size());
  Tables tables;
  std::map<std::pair<int, int>, Emulated> emulated;  // (query, setting)
  Timer total_timer;
  for (size_t qi = 0; qi < queries.size(); ++qi) {
    const SweepQuery& q = queries[qi];
    PreparedQuery p;
    std::string why;
    if (!PrepareQuery(localiser, air, q, max_k, &p, &why)) {
      std::cerr << "air_hloc_sweep: warning: " << q.image.name << ": " << why << "\n";
      AddFailedRows(q, settings, &tables.runs);
      for (size_t si = 0; si < settings.size(); ++si)
        emulated[{static_cast<int>(qi), static_cast<int>(si)}] = Emulated();
      continue;
    }
    AddPairRows(map, localiser, q, p, &tables.pairs);
    for (size_t si = 0; si < settings.size(); ++si) {
      double ms = 0;
      const LocaliseResult r = RunSetting(settings[si], q, &p, &ms);
      AddRunRow(q, settings[si], r, p, ms, &tables.runs);
      emulated[{static_cast<int>(qi), static_cast<int>(si)}] = {
          r.k_star, r.pairs_matched, r.localised(), r.pose.cam_from_world};
    }
    for (const Setting& g : grid) {
      double ms = 0;
      AddGridRow(q, g, RunSetting(g, q, &p, &ms), &tables.grid);
    }
    if (!options.quiet) {
      const int n = std::min<int>(10, static_cast<int>(p.matches.pairs().size()));
      const PoseAttempt& full = localiser.EstimatePose(p.features, q.camera, n, &p.matches);
      std::fprintf(
          stderr, "[%zu/%zu] %s S=%.3f %s; hloc k=10: %s %.3f m\n", qi + 1, queries.size(),
          q.image.name.c_str(), p.class_decision.score,
          DifficultyName(p.class_decision.difficulty).c_str(), full.success ? "ok" : "FAILED",
          full.success ? PositionErrorMeters(q.image.cam_from_world, full.pose.cam_from_world)
                       : kInf);
    }
  }
  std::vector<std::pair<const char*, std::string>> files = {{"runs.csv", tables.runs.text()},
                                                            {"pairs.csv", tables.pairs.text()}};
  if (!grid.empty()) files.insert(files.begin(), {"grid.csv", tables.grid.text()});
  if (!WriteOutputs(out_dir, files, error)) return false;
  summary->sweep_seconds = total_timer.ElapsedMs() / 1000;

  CsvTable timing(
      "query,method,k,k_star,pairs_matched,success,features_ms,retrieval_ms,matching_ms,"
      "pose_ms,total_ms,agrees_with_sweep");
  Timer timing_timer;
  RunTimingPass(options, queries, settings, emulated, &timing, summary);
  summary->timing_seconds = timing_timer.ElapsedMs() / 1000;
  return WriteOutputs(
      out_dir,
      {{"timing.csv", timing.text()},
       {"sweep_meta.csv", MetaText(options, map, queries.size(), air, calibrated, *summary)}},
      error);
}

}  // namespace air_hloc
