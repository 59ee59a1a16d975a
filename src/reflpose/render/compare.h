// Image comparison against an independent renderer (docs/render.md "Against Blender").
#pragma once

#include <vector>

#include "reflpose/io/image_io.h"

namespace reflpose {

struct ImageComparison {
  int pixels = 0;                 // object pixels compared (both masks > 0.5)
  double correlation = 0.0;       // Pearson correlation of per-pixel luminance
  double mean_relative_error = 0; // mean |a - b| / mean(b) over pixels (luminance)
  double scale_ab = 1.0;          // least-squares gain g minimising |g a - b| (exposure mismatch)
};
// Compares RGB images a (ours) and b (reference) on pixels where both masks > 0.5.
ImageComparison CompareOnObject(const Image& a, const Image& b, const Image& mask_a, const Image& mask_b);

// Horizontal strip of equally sized RGB images (for side-by-side figures), with a
// 2-pixel black gap.
Image SideBySide(const std::vector<Image>& images);
// |a - b| scaled by `gain` (RGB), for difference panels.
Image AbsDifference(const Image& a, const Image& b, float gain);

}  // namespace reflpose
