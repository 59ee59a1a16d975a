// matches.png: both views' normal maps (and RMs) side by side with match lines; inliers
// and outliers in different colours.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

struct MatchPanel {
  Image left, right;             // RGB images (normal maps are shown as (n + 1) / 2)
  bool normal_map = false;       // colour-code as normals instead of tone-mapping radiance
  std::vector<Vec2> pl, pr;      // matched positions [px of left / right]
  std::vector<char> inlier;      // per match (empty: all drawn as unknown)
  std::string title;
};

// Panels stacked vertically, each scaled to `height` px. At most max_lines lines per
// panel (an even subsample). Throws std::runtime_error on write failure.
void WriteMatchesPng(const std::vector<MatchPanel>& panels, const std::string& path, int height = 384,
                     int max_lines = 300);

}  // namespace reflpose
