// Correspondence files (`*.corrs.json`, docs/CONVENTIONS.md "File formats").
#pragma once

#include <optional>
#include <string>

#include "reflpose/core/types.h"

namespace reflpose {

struct CorrespondenceFile {
  Correspondences corrs;
  std::optional<Vec2> principal_point;    // optional "principal_point": [cu, cv] [px]
  std::optional<double> pixels_per_unit;  // optional "pixels_per_unit" [px per world unit]
};

// Reads and checks a correspondence file. Throws std::runtime_error with a one-line
// message naming the file and the offending row on any problem (unreadable, malformed
// JSON, missing "pixel_normal", wrong row length, non-numeric or non-finite values).
CorrespondenceFile ReadCorrespondenceFile(const std::string& path);

// Writes a correspondence file (rows in CONVENTIONS.md order, full double precision).
// Throws std::runtime_error if the file cannot be written.
void WriteCorrespondenceFile(const CorrespondenceFile& f, const std::string& path);

}  // namespace reflpose
