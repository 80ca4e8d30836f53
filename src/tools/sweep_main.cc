// air_hloc_sweep: the evaluation sweep of the paper over k (HLoc, AIR, AIR + early exit,
// AIR + everything), and a grid of AIR thresholds: eval/sweep.h. This file only parses
// the command line and reads the queries.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "air_hloc/dataset/dataset.h"
#include "air_hloc/eval/sweep.h"
#include "air_hloc/map/map_file.h"
#include "air_hloc/options/localiser_options_registry.h"
#include "air_hloc/util/file_util.h"
#include "air_hloc/util/text_parse.h"
#include "cli_options.h"
#include "tool_util.h"

namespace {

using namespace air_hloc;

constexpr char kTool[] = "air_hloc_sweep: error: ";

// Comma-separated values; ints must be positive. Ints are sorted and made unique.
bool ParseList(const std::string& text, std::vector<int>* ks, std::string* error) {
  ks->clear();
  std::stringstream ss(text);
  std::string token;
  while (std::getline(ss, token, ',')) {
    int k = 0;
    if (!ParseInt(token, &k) || k < 1) {
      *error = "bad k '" + token + "' in '" + text + "' (need positive integers, comma-separated)";
      return false;
    }
    ks->push_back(k);
  }
  if (ks->empty()) {
    *error = "empty k list";
    return false;
  }
  std::sort(ks->begin(), ks->end());
  ks->erase(std::unique(ks->begin(), ks->end()), ks->end());
  return true;
}

bool ParseList(const std::string& text, std::vector<double>* values, std::string* error) {
  values->clear();
  std::stringstream ss(text);
  std::string token;
  while (std::getline(ss, token, ',')) {
    double v = 0;
    if (!ParseDouble(token, &v)) {
      *error = "bad --grid-gammas value '" + token + "'";
      return false;
    }
    values->push_back(v);
  }
  return true;
}

// The test split's frames, each with its camera; all must have a ground-truth pose.
bool ReadQueries(const std::string& dataset, int max_queries, std::vector<SweepQuery>* queries,
                 std::string* error) {
  PosedImageSet set;
  if (!ReadDataset(dataset, Split::kTest, &set, error)) return false;
  for (const PosedImage& im : set.images) {
    if (!im.has_pose) {
      *error = "test frame " + im.name + " has no ground-truth pose";
      return false;
    }
    queries->push_back({im, set.cameras[im.camera_id]});
  }
  if (max_queries > 0 && static_cast<int>(queries->size()) > max_queries)
    queries->resize(max_queries);
  if (queries->empty()) {
    *error = "no test queries in " + dataset;
    return false;
  }
  return true;
}

// The options the sweep sets per setting (eval/sweep.cc's MakeSetting); every other
// localiser option is a flag, as in air_hloc_localise.
const std::set<std::string> kSweptOptions = {"mode",
                                             "k",
                                             "early_exit",
                                             "escalate_on_failure",
                                             "escalate_unverified",
                                             "guided",
                                             "trust_use_map_model"};

struct SweepArgs {
  std::string map_path, dataset, out_dir, hloc_ks_text = "1,2,3,4,5,10,20,30",
                                          air_ks_text = "4,5,10,20,30";
  std::string grid_text = "0.1,0.15,0.2,0.25,0.3,0.35,0.4,0.45,0.5";
  std::string preset;
  int max_queries = 0;
};

void AddSweepFlags(CLI::App* app, SweepArgs* a, SweepOptions* options) {
  app->add_option("--map", a->map_path, "map file from air_hloc_build_map")->required();
  app->add_option(
         "--dataset", a->dataset,
         "dataset (7-Scenes or Cambridge Landmarks layout): its test split are the queries")
      ->required();
  app->add_option("--out", a->out_dir, "output folder (created)")->required();
  app->add_option("--hloc-ks", a->hloc_ks_text, "HLoc's fixed k values")->capture_default_str();
  app->add_option("--air-ks", a->air_ks_text, "AIR's k values")->capture_default_str();
  app->add_option("--timing-queries", options->timing_queries,
                  "queries (evenly spread) timed with the real Localise per setting; -1: all")
      ->capture_default_str();
  app->add_option("--grid-gammas", a->grid_text,
                  "hand-picked thresholds: every gamma_low <= gamma_high pair from this list is "
                  "evaluated at --grid-k against the calibrated pair (grid.csv); empty: none")
      ->capture_default_str();
  app->add_option("--grid-k", options->grid_k, "k of the threshold grid")->capture_default_str();
  app->add_option("--max-queries", a->max_queries, "only the first N queries (0: all), for trials")
      ->capture_default_str();
  app->add_flag("--quiet", options->quiet, "no per-query output");
}

// -1: go on; otherwise the exit code.
int ParseArgs(int argc, char** argv, SweepArgs* a, SweepOptions* options) {
  CLI::App app{"AIR-HLoc evaluation sweep over k (HLoc, AIR, AIR + early exit)."};
  LocaliserOptions& base = options->base;
  base.num_threads = 1;  // timings are per setting
  AddSweepFlags(&app, a, options);
  OptionRegistry registry;
  RegisterLocaliserOptions(&base, &a->preset, &registry);
  CliOptions cli(&registry, &app, kSweptOptions);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::string error;
  if (!cli.Apply(&error) || !ResolveAirOptions(registry, a->preset, &base, &error) ||
      !ParseList(a->hloc_ks_text, &options->hloc_ks, &error) ||
      !ParseList(a->air_ks_text, &options->air_ks, &error) ||
      !ParseList(a->grid_text, &options->grid_gammas, &error)) {
    std::cerr << kTool << error << "\n";
    return 2;
  }
  if (options->grid_k < 1) {
    std::cerr << kTool << "--grid-k must be >= 1\n";
    return 2;
  }
  base.air.mode = RetrievalMode::kAir;
  base.early_exit.enabled = false;
  options->map_label = a->map_path;
  options->dataset_label = a->dataset;
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  SweepOptions options;
  SweepArgs args;
  if (const int rc = ParseArgs(argc, argv, &args, &options); rc >= 0) return rc;
  std::string error;
  std::vector<SweepQuery> queries;
  if (!ReadQueries(args.dataset, args.max_queries, &queries, &error) ||
      !MakeDirectories(args.out_dir, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  Map map;
  std::unique_ptr<Localiser> localiser;
  if (const int rc = LoadMapAndLocaliser(kTool, args.map_path, MapLoadOptions(), options.base, &map,
                                         &localiser))
    return rc;
  SweepSummary summary;
  if (!RunSweep(options, map, queries, args.out_dir, &summary, &error)) {
    std::cerr << kTool << error << "\n";
    return 1;
  }
  std::printf(
      "swept %zu queries x %d settings in %.0f s; timed %d queries in %.0f s; "
      "%d of %d timed runs disagree with the sweep\n",
      queries.size(), summary.num_settings, summary.sweep_seconds, summary.timed_queries,
      summary.timing_seconds, summary.timing_mismatches, summary.timing_compared);
  return 0;
}
