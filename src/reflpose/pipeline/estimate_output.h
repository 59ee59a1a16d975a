// Files of `reflpose estimate` (issue 6): pose.json, both views' normal maps and RMs, depth,
// matches.png (the three kinds of correspondences), cameras.png and shape.ply.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "reflpose/pipeline/estimate.h"

namespace reflpose {

// pose.json (docs/CONVENTIONS.md): R21, euler_zxz_deg, gbr1 / gbr2 (total, relative to
// the networks' normals), t21 (tz null), ok, message, inliers, timing_s per stage, and one
// entry per round. Null pose fields when !r.ok.
nlohmann::json EstimateToJson(const EstimateResult& r, const EstimateOptions& o);

struct EstimateOutputOptions {
  bool integrate = true;           // fit depth grids to the final normals (depth maps, shape.ply)
  DepthFitOptions depth;           // their options
  std::optional<Mat3> gt_R21;      // drawn in cameras.png when known (bench, demo)
};

// Writes into dir (which must exist): pose.json, view{1,2}_normal.exr/.png (input frame and
// size, 0 outside the mask), view{1,2}_rm_reflection / _rm_normal .exr/.png,
// view{1,2}_depth.exr/.png, matches.png, cameras.png, shape.ply (view 1's surface and view
// 2's rotated into camera 1's frame, centroids aligned since the translation along the
// viewing directions is unobservable). Returns the files written. Throws
// std::runtime_error on a write failure.
std::vector<std::string> WriteEstimateOutputs(const EstimateResult& r, const Image& image1, const Image& mask1,
                                              const Image& image2, const Image& mask2, const EstimateOptions& o,
                                              const EstimateOutputOptions& out, const std::string& dir);

}  // namespace reflpose
