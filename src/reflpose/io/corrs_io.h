// Correspondence files (`*.corrs.json`, docs/CONVENTIONS.md "File formats").
#pragma once

#include <optional>
#include <string>

#include "reflpose/core/types.h"
#include "reflpose/solver/step1.h"

namespace reflpose {

struct CorrespondenceFile {
  Correspondences corrs;
  std::optional<Vec2> principal_point;    // optional "principal_point": [cu, cv] [px]
  std::optional<double> pixels_per_unit;  // optional "pixels_per_unit" [px per world unit]
  // optional "step1": the step-1 model the writer ended with (`reflpose match`: step 1 refined
  // by the dense step and the RM alignment) — {"G21": 3x3, "phi_rad", "theta_rad", "offset_px",
  // "score", "inliers": [pixel_normal row indices]}. `reflpose solve` continues from it (step 2
  // on) unless --rerun-step1. Read back with ok = true and num_inliers set.
  std::optional<Step1Result> step1;
};

// Reads and checks a correspondence file. Throws std::runtime_error with a one-line
// message naming the file and the offending row on any problem (unreadable, malformed
// JSON, missing "pixel_normal", wrong row length, non-numeric or non-finite values).
CorrespondenceFile ReadCorrespondenceFile(const std::string& path);

// Writes a correspondence file (rows in CONVENTIONS.md order, full double precision).
// Throws std::runtime_error if the file cannot be written.
void WriteCorrespondenceFile(const CorrespondenceFile& f, const std::string& path);

}  // namespace reflpose
