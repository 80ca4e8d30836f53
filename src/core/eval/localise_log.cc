#include "air_hloc/eval/localise_log.h"

#include <cstdio>

#include "air_hloc/util/file_util.h"

namespace air_hloc {
namespace {

// Names are quoted only when they need it, so ordinary rows stay easy to grep.
std::string CsvField(const std::string& field) {
  if (field.find_first_of(",\"\r\n") == std::string::npos) return field;
  return CsvQuote(field);
}

}  // namespace

const char* const kLocaliseLogHeader =
    "name,score,difficulty,k,k_star,matches,inliers,success,t_features_ms,t_retrieval_ms,"
    "t_matching_ms,t_pose_ms";
const char* const kLocaliseLogExtraColumns =
    ",pairs_matched,correspondences,distinct_support,confidence,escalated,trust_score,off_plane,"
    "image_coverage,supporting_images,covariance_valid,prior_demoted,map_agreement,view_agreement,"
    "verified_view,depth_spread,evidence_inliers,evidence_inlier_ratio,prior_mahalanobis2,"
    "prior_supported,message";

std::string CsvQuote(const std::string& field) {
  std::string out = "\"";
  for (char c : field) {
    if (c == '"') {
      out += "\"\"";
    } else if (c == '\n' || c == '\r') {
      out += ' ';
    } else {
      out += c;
    }
  }
  out += '"';
  return out;
}

bool WriteLocaliseLog(const std::string& path, const std::vector<LocaliseLogRow>& rows,
                      std::string* error) {
  std::string text = std::string(kLocaliseLogHeader) + kLocaliseLogExtraColumns + "\n";
  char buffer[512];
  for (const LocaliseLogRow& row : rows) {
    const LocaliseResult& r = row.result;
    std::snprintf(buffer, sizeof(buffer),
                  ",%.6f,%s,%d,%d,%d,%d,%d,%.3f,%.3f,%.3f,%.3f,%d,%d,%.2f,%.3f,%d,%.4f,%.3f,%.3f,%"
                  "d,%d,%d,%.3f,%.3f,%.3f,%.3f,%d,%.4f,%.3f,%d,",
                  r.score, DifficultyName(r.difficulty).c_str(), r.k, r.k_star, r.pose.num_matches,
                  r.pose.num_inliers, r.localised() ? 1 : 0, r.times.features_ms,
                  r.times.retrieval_ms, r.times.matching_ms, r.times.pose_ms, r.pairs_matched,
                  r.pose.num_correspondences, r.pose.distinct_support, r.pose.confidence,
                  r.escalated ? 1 : 0, r.trust_score, r.trust.off_plane, r.trust.image_coverage,
                  r.trust.supporting_images, r.pose.covariance_valid ? 1 : 0, r.prior_demoted,
                  r.trust.map_agreement, r.trust.view_agreement, r.trust.verified_view,
                  r.trust.depth_spread, r.trust.inliers, r.trust.inlier_ratio, r.prior_mahalanobis2,
                  r.prior_supported ? 1 : 0);
    text += CsvField(row.name);
    text += buffer;
    text += CsvQuote(r.message);
    text += '\n';
  }
  return WriteFileAtomically(path, text, error);
}

}  // namespace air_hloc
