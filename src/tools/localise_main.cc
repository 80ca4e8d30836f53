// air_hloc_localise: batch localisation of query images against a map.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "air_hloc/dataset/dataset.h"
#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/localiser.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/options/localiser_options_registry.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/timer.h"
#include "cli_options.h"
#include "tool_util.h"

namespace {

constexpr char kTool[] = "air_hloc_localise: error: ";

struct Query {
  std::string name;
  std::string path;
  air_hloc::Camera camera;
  bool has_truth = false;
  air_hloc::Rigid3d cam_from_world;  // ground truth (--dataset only)
};

// A stand-in for a VIO prediction, for benchmarks only: the previous query frame's true
// pose (same sequence), moved by Gaussian noise of the given sigmas, with that noise as
// its covariance. The true motion since that frame is error the covariance does not
// hold, as a VIO's drift would be. With `current`, the query's own true pose plus the
// noise: a VIO that tracked the motion since, whose drift the covariance holds. Either
// way the first frame of a sequence has none (no correction yet).
struct PriorSimulator {
  double sigma_position_m = 0;
  double sigma_rotation_deg = 0;
  bool current = false;
  std::mt19937 rng{7};

  air_hloc::PosePrior Predict(const air_hloc::Rigid3d& truth) {
    std::normal_distribution<double> n(0, 1);
    const double sr = sigma_rotation_deg * M_PI / 180;
    const Eigen::Vector3d dtheta(sr * n(rng), sr * n(rng), sr * n(rng));
    const Eigen::Vector3d dc(sigma_position_m * n(rng), sigma_position_m * n(rng),
                             sigma_position_m * n(rng));
    // world_from_cam = (Exp(dtheta) R_wc, c + dc), the covariance convention of refine.h.
    const Eigen::Quaterniond world_from_cam =
        Eigen::Quaterniond(Eigen::AngleAxisd(dtheta.norm(), dtheta.normalized())) *
        truth.rotation.inverse();
    const Eigen::Vector3d centre = air_hloc::ProjectionCenter(truth) + dc;
    air_hloc::PosePrior prior;
    prior.cam_from_world.rotation = world_from_cam.inverse();
    prior.cam_from_world.translation = -(prior.cam_from_world.rotation * centre);
    prior.covariance.setZero();
    for (int i = 0; i < 3; ++i) prior.covariance(i, i) = std::max(sr * sr, 1e-12);
    for (int i = 3; i < 6; ++i)
      prior.covariance(i, i) = std::max(sigma_position_m * sigma_position_m, 1e-12);
    return prior;
  }
};

// The sequence folder of a 7-Scenes name ("seq-05/frame-000012.color.jpg" -> "seq-05").
std::string SequenceOf(const std::string& name) { return name.substr(0, name.find('/')); }

// Everything the command line sets.
struct LocaliseArgs {
  std::string map_path, dataset, queries_path, images_root, out, log_path, preset;
  std::string covariance_out, sim_prior, sim_prior_poses;
  bool quiet = false;
  air_hloc::LocaliserOptions options;
  air_hloc::MapLoadOptions load;
  PriorSimulator simulator;
  bool simulate_prior = false;
  bool rerank_by_prior = true;
  // --sim-prior-poses: the true poses the simulated prior starts from, by query name.
  std::map<std::string, air_hloc::Rigid3d> prior_truth;
};

// The tool's own flags; the localiser's and the map loading's come from the registry.
void AddToolFlags(CLI::App* app, LocaliseArgs* a) {
  app->add_option("--map", a->map_path, "map file from air_hloc_build_map")->required();
  auto* ds =
      app->add_option("--dataset", a->dataset,
                      "dataset (7-Scenes or Cambridge Landmarks layout): localise its test split");
  auto* ql =
      app->add_option("--queries", a->queries_path, "hloc query list: name MODEL w h params");
  app->add_option("--images", a->images_root, "image root for --queries");
  ds->excludes(ql);
  app->add_option("--out", a->out, "results file (name qw qx qy qz tx ty tz)")->required();
  app->add_option("--log", a->log_path, "per-query CSV log");
  app->add_option("--covariance-out", a->covariance_out,
                  "write the covariance of each localised query with a valid one");
  app->add_option("--sim-prior", a->sim_prior,
                  "benchmark: SIGMA_M,SIGMA_DEG: a simulated VIO prior from the previous query "
                  "frame's true pose plus noise (needs --dataset)");
  app->add_flag("--sim-prior-current", a->simulator.current,
                "benchmark: the simulated prior is the query's own true pose plus the noise");
  app->add_flag("!--sim-prior-no-rerank", a->rerank_by_prior,
                "benchmark: the simulated prior does not re-rank retrieval (trust only)");
  app->add_option("--sim-prior-poses", a->sim_prior_poses,
                  "benchmark: the simulated prior starts from these poses (results format, by "
                  "query name) instead of the dataset's, e.g. another scene's path for "
                  "out-of-map queries of a robot that believes it is on that path");
  app->add_flag("--quiet", a->quiet, "no per-query output");
}

// -1: go on; otherwise the exit code (the message is out).
int CheckArgs(const LocaliseArgs& a) {
  if (a.dataset.empty() && a.queries_path.empty()) {
    std::cerr << kTool << "give --dataset DIR or --queries LIST --images ROOT\n";
    return 2;
  }
  if (!a.queries_path.empty() && a.images_root.empty()) {
    std::cerr << kTool << "--queries needs --images ROOT\n";
    return 2;
  }
  return -1;
}

int ParseSimPrior(LocaliseArgs* a) {
  a->simulate_prior = !a->sim_prior.empty();
  if (!a->simulate_prior &&
      (a->simulator.current || !a->rerank_by_prior || !a->sim_prior_poses.empty())) {
    std::cerr << kTool
              << "--sim-prior-current, --sim-prior-no-rerank and --sim-prior-poses need "
                 "--sim-prior\n";
    return 2;
  }
  if (!a->simulate_prior) return -1;
  PriorSimulator& sim = a->simulator;
  char comma = 0;
  std::stringstream ss(a->sim_prior);
  if (!(ss >> sim.sigma_position_m >> comma >> sim.sigma_rotation_deg) || comma != ',' ||
      !(sim.sigma_position_m >= 0) || !(sim.sigma_rotation_deg >= 0)) {
    std::cerr << kTool << "--sim-prior '" << a->sim_prior << "' is not SIGMA_M,SIGMA_DEG >= 0\n";
    return 2;
  }
  if (a->dataset.empty()) {
    std::cerr << kTool << "--sim-prior needs --dataset (ground truth)\n";
    return 2;
  }
  if (!a->sim_prior_poses.empty()) {
    std::vector<air_hloc::PoseResult> poses;
    std::string error;
    if (!air_hloc::ReadResults(a->sim_prior_poses, &poses, &error)) {
      std::cerr << kTool << "--sim-prior-poses: " << error << "\n";
      return 2;
    }
    for (const air_hloc::PoseResult& p : poses) a->prior_truth[p.name] = p.cam_from_world;
  }
  return -1;
}

// -1: go on; otherwise the exit code.
int ParseArgs(int argc, char** argv, LocaliseArgs* a) {
  using namespace air_hloc;
  CLI::App app{"Localise query images against an AIR-HLoc map."};
  AddToolFlags(&app, a);
  OptionRegistry registry;
  RegisterLocaliserOptions(&a->options, &a->preset, &registry);
  RegisterMapLoadOptions(&a->load.memory_map, &a->load.verify_checksum, &registry);
  CliOptions cli(&registry, &app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (const int rc = CheckArgs(*a); rc >= 0) return rc;
  std::string error;
  if (!cli.Apply(&error) || !ResolveAirOptions(registry, a->preset, &a->options, &error)) {
    std::cerr << kTool << error << "\n";
    return 2;
  }
  return ParseSimPrior(a);
}

// 0 or the exit code.
int ReadQueries(const LocaliseArgs& a, std::vector<Query>* queries) {
  using namespace air_hloc;
  std::string error;
  if (!a.dataset.empty()) {
    PosedImageSet set;
    int skipped = 0;
    if (!ReadDataset(a.dataset, Split::kTest, &set, &error, &skipped)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
    if (skipped > 0) {
      std::cerr << "air_hloc_localise: left out " << skipped
                << " queries that the dataset's model has no pose or calibration for\n";
    }
    for (const PosedImage& im : set.images)
      queries->push_back(
          {im.name, im.image_path, set.cameras[im.camera_id], true, im.cam_from_world});
  } else {
    std::vector<QueryEntry> entries;
    if (!ReadQueryList(a.queries_path, &entries, &error)) {
      std::cerr << kTool << error << "\n";
      return 1;
    }
    for (const QueryEntry& e : entries)
      queries->push_back({e.name, JoinPath(a.images_root, e.name), e.camera, false, Rigid3d()});
  }
  for (const Query& q : *queries) {
    if (!FileExists(q.path)) {
      std::cerr << kTool << "query image " << q.path << " does not exist\n";
      return 1;
    }
  }
  return 0;
}

void PrintMapSummary(const LocaliseArgs& a, const air_hloc::Map& map,
                     const air_hloc::Localiser& localiser, double load_ms) {
  using namespace air_hloc;
  const std::string preset_warning = PresetWarning(a.preset, map.global_model);
  if (!preset_warning.empty())
    std::cerr << "air_hloc_localise: warning: " << preset_warning << "\n";
  const AirOptions& air = localiser.effective_air();
  const LocaliserOptions& o = a.options;
  std::fprintf(stderr, "map: %d images, %zu points, loaded in %.0f ms%s; mode %s k=%d",
               map.NumImages(), map.points3d.size(), load_ms,
               map.IsMemoryMapped() ? " (memory-mapped)" : "",
               air.mode == RetrievalMode::kAir ? "air" : "fixed", air.k);
  if (air.mode == RetrievalMode::kAir)
    std::fprintf(stderr, " gamma=(%.3f, %.3f)%s early_exit=%s escalate=%s guided=%s", air.gamma_low,
                 air.gamma_high,
                 o.use_calibrated_thresholds && map.calibrated.valid ? " (calibrated)" : "",
                 o.early_exit.enabled ? "on" : "off", o.escalate_on_failure ? "on" : "off",
                 o.guided.enabled ? "on" : "off");
  std::fprintf(stderr, "\n");
}

// What the queries gave, for the output files and the summary.
struct LocaliseOutputs {
  std::vector<air_hloc::PoseResult> results;
  std::vector<air_hloc::PoseCovariance> covariances;
  std::vector<air_hloc::LocaliseLogRow> rows;
  std::vector<double> ratios, t1, t2, t3, t4, pairs;
};

// Where the simulated prior starts for query q: --sim-prior-poses or the dataset's truth.
const air_hloc::Rigid3d* PriorTruth(const LocaliseArgs& a, const Query& q) {
  if (a.sim_prior_poses.empty()) return q.has_truth ? &q.cam_from_world : nullptr;
  const auto it = a.prior_truth.find(q.name);
  return it == a.prior_truth.end() ? nullptr : &it->second;
}

void LocaliseOne(LocaliseArgs* a, const air_hloc::Localiser& localiser,
                 const std::vector<Query>& queries, size_t i, LocaliseOutputs* out) {
  using namespace air_hloc;
  const Query& q = queries[i];
  LocaliseLogRow row;
  row.name = q.name;
  const cv::Mat image = cv::imread(q.path, cv::IMREAD_COLOR);
  LocaliseOverrides overrides;
  if (a->simulate_prior && i > 0 && SequenceOf(queries[i - 1].name) == SequenceOf(q.name)) {
    if (const Rigid3d* truth = PriorTruth(*a, a->simulator.current ? q : queries[i - 1])) {
      overrides.prior = a->simulator.Predict(*truth);
      overrides.rerank_by_prior = a->rerank_by_prior;
    }
  }
  if (image.empty()) {
    row.result.message = "cannot read image " + q.path;
    std::cerr << "air_hloc_localise: warning: " << row.result.message << "\n";
  } else if (!localiser.Localise(image, q.camera, overrides, &row.result)) {
    std::cerr << "air_hloc_localise: warning: " << q.name << ": " << row.result.message << "\n";
  }
  const LocaliseResult& r = row.result;
  if (r.localised()) out->results.push_back({q.name, r.pose.cam_from_world});
  if (r.localised() && r.pose.covariance_valid)
    out->covariances.push_back({q.name, r.pose.covariance});
  if (r.k > 0) out->ratios.push_back(static_cast<double>(r.k_star) / r.k);
  out->pairs.push_back(r.pairs_matched);
  out->t1.push_back(r.times.features_ms);
  out->t2.push_back(r.times.retrieval_ms);
  out->t3.push_back(r.times.matching_ms);
  out->t4.push_back(r.times.pose_ms);
  if (!a->quiet) {
    std::fprintf(stderr, "[%zu/%zu] %s S=%.3f %s k*=%d pairs=%d inliers=%d %s %.0f ms\n", i + 1,
                 queries.size(), q.name.c_str(), r.score, DifficultyName(r.difficulty).c_str(),
                 r.k_star, r.pairs_matched, r.pose.num_inliers,
                 r.localised() ? "ok" : ("FAILED: " + r.message).c_str(), r.times.total_ms());
  }
  out->rows.push_back(std::move(row));
}

// 0 or the exit code.
int WriteOutputs(const LocaliseArgs& a, const LocaliseOutputs& o, size_t num_queries) {
  using namespace air_hloc;
  std::string error;
  if (!WriteResults(a.out, o.results, &error) ||
      (!a.log_path.empty() && !WriteLocaliseLog(a.log_path, o.rows, &error)) ||
      (!a.covariance_out.empty() && !WriteCovariances(a.covariance_out, o.covariances, &error))) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  double mean_ratio = 0, mean_pairs = 0;
  for (double r : o.ratios) mean_ratio += r / o.ratios.size();
  for (double p : o.pairs) mean_pairs += p / o.pairs.size();
  std::printf("localised %zu / %zu queries; retrieved ratio k*/k %.3f; pairs matched %.2f\n",
              o.results.size(), num_queries, mean_ratio, mean_pairs);
  std::printf("median ms: features %.1f, retrieval %.1f, matching %.1f, pose %.1f\n", Median(o.t1),
              Median(o.t2), Median(o.t3), Median(o.t4));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  LocaliseArgs args;
  if (const int rc = ParseArgs(argc, argv, &args); rc >= 0) return rc;
  std::vector<Query> queries;
  if (const int rc = ReadQueries(args, &queries)) return rc;

  Map map;
  std::unique_ptr<Localiser> localiser;
  double load_ms = 0;
  if (const int rc = LoadMapAndLocaliser(kTool, args.map_path, args.load, args.options, &map,
                                         &localiser, &load_ms))
    return rc;
  PrintMapSummary(args, map, *localiser, load_ms);

  LocaliseOutputs outputs;
  for (size_t i = 0; i < queries.size(); ++i) LocaliseOne(&args, *localiser, queries, i, &outputs);
  return WriteOutputs(args, outputs, queries.size());
}
