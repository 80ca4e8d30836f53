// air_hloc_evaluate: accuracy of a results file against a dataset's ground truth.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <map>

#include "air_hloc/dataset/dataset.h"
#include "air_hloc/dataset/hloc_io.h"
#include "air_hloc/eval/localise_log.h"
#include "air_hloc/eval/metrics.h"
#include "air_hloc/util/file_util.h"

namespace {

void PrintRow(const std::string& label, const air_hloc::EvaluationSummary& s) {
  std::printf("%-8s %5d %5d %9.3f %9.3f %8.2f %8.2f", label.c_str(), s.num_queries,
              s.num_queries - s.num_localised, s.mean_position_m, s.median_position_m,
              s.mean_rotation_deg, s.median_rotation_deg);
  for (double r : s.recalls) std::printf(" %8.1f%%", 100.0 * r);
  std::printf("\n");
}

// One NEES line; condition empty for all queries.
void PrintNees(const std::string& condition, const air_hloc::NeesSummary& n) {
  std::printf(
      "NEES%s%s: %d of %d localised queries have a covariance; inside their 95 %% ellipsoid "
      "(chi2 6 dof): %.1f %%; NEES median %.2f, p95 %.2f (consistent: 95 %%, 5.35, 12.59)\n",
      condition.empty() ? "" : " ", condition.c_str(), n.num_with_covariance, n.num_localised,
      100 * n.inside_95, n.median, n.p95);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace air_hloc;
  CLI::App app{"Evaluate localisation results: ATE/ARE (mean, median) and recalls."};
  std::string results_path, dataset, per_query_path;
  app.add_option("--results", results_path, "results: name qw qx qy qz tx ty tz")->required();
  app.add_option(
         "--dataset", dataset,
         "dataset (7-Scenes or Cambridge Landmarks layout) with the test split's ground truth")
      ->required();
  app.add_option("--per-query", per_query_path,
                 "also write name,condition,localised,ate_m,are_deg per query (inf: not "
                 "localised), and nees with --covariances (empty: no covariance)");
  std::string covariances_path;
  app.add_option("--covariances", covariances_path,
                 "covariances from air_hloc_localise --covariance-out: report NEES");
  CLI11_PARSE(app, argc, argv);

  std::string error;
  std::vector<PoseResult> results;
  PosedImageSet gt;
  std::vector<PoseError> errors;
  std::vector<PoseCovariance> covariances;
  if (!ReadResults(results_path, &results, &error) ||
      (!covariances_path.empty() && !ReadCovariances(covariances_path, &covariances, &error)) ||
      !ReadDataset(dataset, Split::kTest, &gt, &error) ||
      !ComputePoseErrors(results, covariances, gt, &errors, &error)) {
    std::cerr << "air_hloc_evaluate: error: " << error << "\n";
    return 1;
  }
  if (!per_query_path.empty()) {
    const bool with_nees = !covariances_path.empty();
    std::string text =
        std::string("name,condition,localised,ate_m,are_deg") + (with_nees ? ",nees\n" : "\n");
    char buf[96];
    for (size_t i = 0; i < errors.size(); ++i) {
      const PoseError& e = errors[i];
      if (e.localised) {
        std::snprintf(buf, sizeof(buf), ",1,%.6f,%.5f", e.position_m, e.rotation_deg);
      } else {
        std::snprintf(buf, sizeof(buf), ",0,inf,inf");
      }
      text += CsvQuote(e.name) + "," + CsvQuote(gt.images[i].condition) + buf;
      if (with_nees) {
        std::snprintf(buf, sizeof(buf), ",%.6g", e.nees);
        text += e.has_covariance ? std::string(buf) : std::string(",");
      }
      text += "\n";
    }
    if (!WriteFileAtomically(per_query_path, text, &error)) {
      std::cerr << "air_hloc_evaluate: error: " << error << "\n";
      return 1;
    }
  }
  const auto thresholds = DefaultRecallThresholds();
  std::printf("%-8s %5s %5s %9s %9s %8s %8s", "subset", "n", "fail", "ATE_mean", "ATE_med",
              "ARE_mean", "ARE_med");
  for (const auto& t : thresholds) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%gm,%gdeg", t.meters, t.degrees);
    std::printf(" %9s", buf);
  }
  std::printf("\n");
  PrintRow("all", Summarise(errors, thresholds));
  // Per condition (day, blur, night) when the dataset says.
  std::map<std::string, std::vector<PoseError>> by_condition;
  for (size_t i = 0; i < gt.images.size(); ++i) {
    if (!gt.images[i].condition.empty()) by_condition[gt.images[i].condition].push_back(errors[i]);
  }
  if (by_condition.size() > 1) {
    for (const auto& [condition, subset] : by_condition)
      PrintRow(condition, Summarise(subset, thresholds));
  }
  if (!covariances_path.empty()) {
    PrintNees("", SummariseNees(errors));
    // Per condition too: a covariance can be honest by day and overconfident at night.
    if (by_condition.size() > 1) {
      for (const auto& [condition, subset] : by_condition)
        PrintNees(condition, SummariseNees(subset));
    }
  }
  return 0;
}
