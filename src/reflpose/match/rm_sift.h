// Reflection correspondences by SIFT on the two reflectance maps (an alternative to the
// learned RM features, measured beside them in docs/matching.md): keypoints of the
// tone-mapped RMs (log(1 + E / c), upsampled), a ratio test and a mutual check. The RM
// texture is the environment itself, so where the environment has structure (windows,
// lamps, horizons) SIFT's local affine tolerance copes with the GBR and view warps.
#pragma once

#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {

struct RmSiftOptions {
  float min_local_confidence = 0.05f;  // keypoints where the 7x7 mean confidence reaches this
  double contrast_threshold = 0.02;    // SIFT contrast threshold (OpenCV default 0.04)
  int upsample = 2;             // SIFT runs on the RM upsampled by this factor
  double ratio = 0.8;           // Lowe ratio test
  bool mutual = true;           // keep only mutual nearest neighbours
  int max_features = 2000;      // per RM
  std::string Check() const;
};

struct RmKeyMatch {
  Vec2 p1, p2;            // texel coordinates in each RM (x = column + 0.5, y = row + 0.5)
  float distance = 0.0f;  // descriptor distance
};

// Both grids must share a size and be in the reflection layout (std::invalid_argument).
std::vector<RmKeyMatch> MatchRmSift(const RmGrid& rm1, const RmGrid& rm2, const RmSiftOptions& options = {});

}  // namespace reflpose
