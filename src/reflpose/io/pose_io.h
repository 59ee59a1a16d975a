// Pose files (`pose.json`, docs/CONVENTIONS.md "File formats").
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "reflpose/solver/two_step.h"

namespace reflpose {

// The pose.json document of a solver report: R21, euler_zxz_deg, gbr1, gbr2, t21 (tz
// null: unobservable), eta_resolved, inliers, timing_s, and the per-step details. When
// eta is not resolved, R21, euler_zxz_deg, gbr1, gbr2 and t21 are null and the step-1
// result (G21, phi, theta) is still given.
nlohmann::json PoseReportToJson(const SolverReport& r, const SolverOptions& opt);

// The pose fields of a pose.json without a pose: R21, euler_zxz_deg, gbr1, gbr2 null and
// t21 = [null, null, null].
void SetNullPose(nlohmann::json* j);

}  // namespace reflpose
