// `reflpose bench shape`: single-view accuracy on pair directories with ground-truth
// normals (issue 5 acceptance). Per view, in the working-size crop: mean angular normal
// error raw and after the best-fitting GBR (FitGbr), for the networks' normals, the
// depth-integrated normals and the silhouette-inflation baseline; the RM error where
// observed (texels hit by the ground-truth normals' samples; reference = the splat of the
// image at the ground-truth normals), raw and after undoing the fitted GBR.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/shape/depth_fit.h"

namespace reflpose {

struct ShapeBenchOptions {
  std::string model;       // single-view model (.pt)
  int max_pairs = 0;       // 0 = all pairs
  int work_size = 128;     // crop side [px]
  int iterations = 0;      // alternations (0 = the model's)
  bool flip_average = false;  // test-time flip averaging (SfsEstimator::SetFlipAveraging)
  bool integrate = true;   // also evaluate the depth-integrated normals
  DepthFitOptions depth;   // depth-grid fit
  std::string viz_path;    // figure (PNG) of the first viz_count views; empty = none
  int viz_count = 6;       // views in the figure
  int threads = 2;         // torch threads
};

// Errors of one method on one view: normals [deg] raw / after GBR, RM relative L1 raw / after GBR.
struct ShapeErrors {
  double raw_deg = 0.0, gbr_deg = 0.0;
  double rm_raw = -1.0, rm_gbr = -1.0;
  Gbr gbr;
};

struct ShapeViewResult {
  std::string pair;
  int view = 1;
  ShapeErrors net, fit, base;  // networks, depth-integrated, silhouette baseline
  ShapeErrors net_splat;       // network normals with the splat + push-pull RM (EstimateRm) instead of the RM network's
  double time_net_s = 0.0, time_fit_s = 0.0;
};

std::vector<ShapeViewResult> RunShapeBench(const std::string& pairs_dir, const ShapeBenchOptions& options,
                                           const std::function<void(int, int)>& progress = {});

}  // namespace reflpose
