#include "air_hloc/localise/match_schedule.h"

#include <algorithm>

namespace air_hloc {
namespace {

// A batch of ee.batch_size images at a time. After each batch but the last, the pose from
// all but the newest image must have enough inliers, be confident, and explain the newest
// image's correspondences; then the pose from all matched images is final. A query that
// needs all k* images is not verified: with escalate_unverified it goes on to k (checking
// the last batch too was tried: 0.1 pairs fewer on gallery, but a repeated picture then
// verified a pose 2 m off that k images correct).
MatchSchedule RunEarlyExit(const EarlyExitOptions& ee, int k_star, const ScheduleSteps& steps) {
  MatchSchedule schedule;
  int n = 0;
  while (n < k_star) {
    n = std::min(k_star, n + ee.batch_size);
    steps.match_first(n);
    if (n < 2 || n == k_star) continue;
    const PoseAttempt& candidate = steps.pose_of_first(n - 1);
    if (!IsStrongPose(ee, candidate)) continue;
    int total = 0;
    const int agree = steps.count_agreeing(n - 1, candidate.pose.cam_from_world, &total);
    if (agree >= ee.min_next_agreeing && agree >= ee.min_next_inlier_ratio * total) {
      schedule.verified = true;
      break;
    }
  }
  schedule.pairs_used = n;
  return schedule;
}

// Whether the pose from pairs [0, n) is one the query would be reported with (with
// escalate_untrusted, also by the trust model).
bool Accepted(const LocaliserOptions& options, const ScheduleSteps& steps, int n) {
  if (!steps.pose_of_first(n).success) return false;
  return !options.escalate_untrusted || !steps.trusted || steps.trusted(n);
}

// From k on: the next k images while the matched ones give no accepted pose (or, with
// escalate_weak_beyond_k, no strong one). A wide baseline leaves few correct matches in
// each image, so more images add them up; only the queries without such a pose pay.
void EscalateBeyondK(const LocaliserOptions& options, int k, const ScheduleSteps& steps,
                     MatchSchedule* schedule) {
  if (k < 1 || schedule->pairs_used < k) return;
  for (int depth = 2; depth <= options.escalation_depth; ++depth) {
    const int n = std::min(depth * k, steps.num_ranked);
    if (n <= schedule->pairs_used) return;
    const int m = schedule->pairs_used;
    if (Accepted(options, steps, m) && (!options.escalate_weak_beyond_k ||
                                        IsStrongPose(options.early_exit, steps.pose_of_first(m))))
      return;
    steps.match_first(n);
    schedule->pairs_used = n;
    ++schedule->deeper;
  }
}

}  // namespace

bool IsStrongPose(const EarlyExitOptions& options, const PoseAttempt& attempt) {
  return attempt.success && attempt.pose.num_inliers >= options.min_inliers &&
         attempt.pose.confidence >= options.min_confidence;
}

MatchSchedule RunMatchSchedule(const LocaliserOptions& options, RetrievalMode mode,
                               const AirDecision& decision, const ScheduleSteps& steps) {
  const bool air = mode == RetrievalMode::kAir;
  MatchSchedule schedule;
  if (options.early_exit.enabled && air) {
    schedule = RunEarlyExit(options.early_exit, decision.k_star, steps);
  } else {
    steps.match_first(decision.k_star);
    schedule.pairs_used = decision.k_star;
  }
  const bool unverified =
      options.early_exit.enabled && options.escalate_unverified && !schedule.verified;
  if (air && decision.k > schedule.pairs_used &&
      ((options.escalate_on_failure && !Accepted(options, steps, schedule.pairs_used)) ||
       unverified)) {
    steps.match_first(decision.k);
    schedule.pairs_used = decision.k;
    schedule.escalated = true;
  }
  if (air && options.escalate_on_failure && (schedule.escalated || decision.k_star == decision.k)) {
    EscalateBeyondK(options, decision.k, steps, &schedule);
  }
  return schedule;
}

}  // namespace air_hloc
