// Display encodings shared by the PNG outputs (matches.png, shape figures, `reflpose shape`):
// normal maps as (n + 1) / 2 (black where n = 0), radiance tone-mapped with the 99th
// percentile as white and a 1/2.2 gamma. Results are RGB in [0, 1], display-encoded
// (write them with WritePng(..., srgb_encode = false)).
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"

namespace reflpose {

Image DisplayRgb(const Image& im, bool normal_map);

// Depth map (1 channel) as grey: near = white, far = dark, 0 (background) black; the range
// is the 1st to 99th percentile of the non-zero-mask pixels.
Image DisplayDepth(const Image& depth, const Image& mask);

struct GridCell {
  Image image;              // any size (shown scaled to the row height)
  bool normal_map = false;  // colour-code as normals instead of tone-mapping
  std::string label;        // printed above the cell
};

// Rows of cells (each row scaled to `height` px) stacked vertically into one PNG. Throws
// std::runtime_error on write failure.
void WriteImageGrid(const std::vector<std::vector<GridCell>>& rows, const std::string& path, int height = 160);

// Binary little-endian PLY point cloud with normals (x y z nx ny nz as float).
// Throws std::runtime_error on write failure or size mismatch.
void WritePly(const std::string& path, const std::vector<float>& xyz, const std::vector<float>& normals);

}  // namespace reflpose
