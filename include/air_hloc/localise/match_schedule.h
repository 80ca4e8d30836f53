// Which of the ranked pairs a query uses, and the pairs and poses it has made so far.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "air_hloc/localise/correspondences.h"
#include "air_hloc/localise/options.h"
#include "air_hloc/localise/result.h"

namespace air_hloc {

// PnP from some pairs: the pose, or why there is none.
struct PoseAttempt {
  bool success = false;
  std::string message;  // why not, or empty
  PoseEstimate pose;
};

// One query's matches with its ranked images, and the poses from leading runs of them,
// made on demand and kept (Localiser::Match and Localiser::EstimatePose). Localise makes
// one per call. An evaluation sweep keeps one per query across many settings so that each
// pair is matched and each pose estimated once; that is valid for localisers of one map
// whose matcher, RANSAC, refinement, confidence and covisibility options agree (they may
// differ in retrieval, AIR, k, early exit, escalation, guided matching and trust). A ranking that
// differs from the kept one drops the kept pairs from the first difference on, with the
// poses that used them.
class QueryMatches {
 public:
  const std::vector<PairMatches>& pairs() const { return pairs_; }

 private:
  friend class Localiser;
  std::vector<PairMatches> pairs_;    // of ranks 0, 1, ...
  std::map<int, PoseAttempt> poses_;  // by the number of leading pairs used
};

struct MatchSchedule {
  int pairs_used = 0;
  bool verified = false;  // early exit stopped on a verified pose
  bool escalated = false;
  int deeper = 0;  // escalations beyond k (to 2k, 3k, ...)
};

// What the schedule asks of the pipeline.
struct ScheduleSteps {
  // Makes pairs [0, n) of the ranking available (n only grows).
  std::function<void(int n)> match_first;
  // The pose from pairs [0, n).
  std::function<const PoseAttempt&(int n)> pose_of_first;
  // Correspondences of pair i that cam_from_world explains; *total gets the pair's count.
  std::function<int(int i, const Rigid3d& cam_from_world, int* total)> count_agreeing;
  // Whether the pose from pairs [0, n), a success, passes the map's trust model (null:
  // every pose does).
  std::function<bool(int n)> trusted;
  // Images in the ranking (at least the decision's k): escalation beyond k stops there.
  int num_ranked = 0;
};

// A pose that early exit would take as a candidate: enough inliers and confident. Below
// it, escalation beyond k goes on with escalate_weak_beyond_k.
bool IsStrongPose(const EarlyExitOptions& options, const PoseAttempt& attempt);

// The k* of the decision; in AIR mode with early exit, matched in batches in rank order
// until a verified pose exists; with escalation, on to k when the pairs give no pose (or,
// with escalate_unverified, no verified one); from k, on to 2k, 3k, ... (escalation_depth)
// while there is no pose (escalate_weak_beyond_k: no strong one). With escalate_untrusted, a
// pose the trust model rejects is no pose.
MatchSchedule RunMatchSchedule(const LocaliserOptions& options, RetrievalMode mode,
                               const AirDecision& decision, const ScheduleSteps& steps);

}  // namespace air_hloc
