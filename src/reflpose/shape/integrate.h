// Least-squares integration of a normal map into a depth map (orthographic, pixel units),
// and mask-aware sampling of the result. Unlike FitDepthGrid (depth_fit.h) there is no
// prior: a GBR-distorted normal map integrates to the GBR-distorted depth
// lambda d + mu u + nu v (CONVENTIONS.md), up to one constant per connected region.
#pragma once

#include <string>

#include "reflpose/core/image.h"

namespace reflpose {

struct IntegrateOptions {
  double max_slope = 6.0;   // |dz/du|, |dz/dv| clamp (about 80 deg from the view) [px / px]
  // Robust integration: after the least-squares solve, this many reweighted solves (IRLS) in
  // which a difference row whose residual |z_q - z_p - g| exceeds robust_scale is down-weighted
  // by robust_scale / |residual| (a Huber loss): inconsistent gradients across a depth
  // discontinuity (self-occlusion) then stay at the discontinuity instead of being spread over
  // the region. 0 = plain least squares.
  int robust_iterations = 0;
  double robust_scale = 0.5;  // [px]
  bool robust_cauchy = false;  // Cauchy weights 1 / (1 + (r / scale)^2) instead of Huber's
  std::string Check() const;
};

// normals: H x W x 3 unit normals (n_z < 0 on the object); mask: H x W x 1 (> 0.5 = object).
// Each 4-neighbour pair inside the mask contributes z_q - z_p = (g_p + g_q) / 2 with
// g = -n_x / n_z (resp. -n_y / n_z), weighted by min(-n_z) of the pair so that grazing pixels
// count less. Every connected region is solved separately and has zero mean.
// Returns H x W x 1 depth [px] (+z away from the camera), 0 outside the mask.
// Throws std::invalid_argument on a size mismatch or bad options.
Image IntegrateNormals(const Image& normals, const Image& mask, const IntegrateOptions& options = {});

// Bilinear depth at (x, y) (pixel centres at +0.5) from the mask's pixels only (weights
// renormalised). Returns false when none of the four neighbours is in the mask.
bool SampleMaskedDepth(const Image& depth, const Image& mask, double x, double y, double* z);

}  // namespace reflpose
