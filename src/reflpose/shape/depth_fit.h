// Depth-grid integration of predicted normals (paper supplement D; REFERENCE-NOTES
// "Single-view shape"): a depth grid, coarse to fine (16^2 to 64^2, each level
// upsampled bicubically to the image and initialised from the previous one; the first from
// the silhouette's convex bump), fitted with Adam (LibTorch autograd) to
//   mean_P (1 - cos(N[u,v], n_pred))                      (angle to the predicted normals)
//   + boundary_weight * mean_boundary (1 - cos(N, b))      (occluding boundary: N _|_ view,
//                                                           along the outward 2D normal b)
//   + reg_weight * || mean_P N - (0, 0, mean_nz) ||^2      (L_reg: fronto-parallel, flatness)
// N is the normal of the depth surface (central differences). The result is integrable
// normals and a depth map.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"

namespace reflpose {

struct DepthFitOptions {
  std::vector<int> grid_sizes = {16, 32, 64};       // coarse-to-fine grid sides (clamped to the image);
                                                    // each level is fitted at twice its side
  int iterations_per_level = 100;                   // Adam steps per level
  double learning_rate = 0.02;                      // Adam step (depth in half-image units)
  double boundary_weight = 1e-2;                    // occluding-boundary term (REFERENCE: 1e-2)
  double reg_weight = 10.0;                         // L_reg weight (REFERENCE: 10)
  double mean_nz = -0.698;                          // L_reg target mean n_z of the training shapes (REFERENCE)
  int threads = 2;                                  // torch threads
  std::string Check() const;
};

struct DepthFitResult {
  Image depth;    // H x W x 1 camera-frame depth z (+z away from the camera) [px], 0 outside the mask
  Image normals;  // H x W x 3 normals of the fitted surface, 0 outside the mask
  double loss = 0.0;              // final total loss
  double data_error_deg = 0.0;    // mean angle between fitted and predicted normals [deg]
};

// normals: H x W x 3 predicted unit normals; mask: H x W x 1; init_height (optional, may be
// empty): H x W x 1 starting height toward the camera [px] (e.g. InflateSilhouette).
// Throws std::invalid_argument on size mismatch, an empty mask or bad options.
DepthFitResult FitDepthGrid(const Image& normals, const Image& mask, const Image& init_height,
                            const DepthFitOptions& options = {});

}  // namespace reflpose
