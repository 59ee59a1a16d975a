// Estimating a camera-view reflectance map from a normal map and the image (paper 3.3;
// REFERENCE-NOTES "Single-view shape"): each object pixel is a sample (n, radiance) of
// E(n); samples are splatted bilinearly onto the hemisphere grid, holes are filled by
// push-pull, and each texel keeps a confidence from the weight it received.
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {

struct RmEstimateOptions {
  int size = 128;                           // S: grid side [texels] (REFERENCE: 128)
  RmLayout layout = RmLayout::kReflection;  // grid layout (REFERENCE: reflection)
  double confidence_weight = 1.0;           // splat weight giving confidence 1 - 1/e
  bool fill_holes = true;                   // push-pull fill of unobserved texels
  float min_coverage = 0.5f;                // mask value below which a pixel is ignored
  // > 0: each sample's normal is first replaced by the Gaussian-weighted mean (this sigma [px],
  // over the mask's pixels, renormalised) of its neighbours' unit normals: per-pixel noise in the
  // normals scatters a sharp light over the map by twice its angle. 0 = the normals as given.
  double normal_smooth_sigma = 0.0;
  std::string Check() const;                // empty when valid
};

// The smoothing of RmEstimateOptions::normal_smooth_sigma: every pixel with mask >= min_coverage and a
// finite, non-zero normal gets the renormalised Gaussian-weighted mean of such pixels' unit normals
// (others unchanged).
Image SmoothNormalsInMask(const Image& normals, const Image& mask, double sigma, float min_coverage);

// Throws std::invalid_argument with a one-line reason on bad input: size mismatch between
// the three images, wrong channel counts, an empty mask, or a non-finite / zero-length
// normal or non-finite radiance inside the mask. Normals may be GBR-distorted (then the
// map is E'(n) of eq. 9) and need not be unit length.
RmGrid EstimateRm(const Image& normals, const Image& radiance, const Image& mask,
                  const RmEstimateOptions& options = {});

// Push-pull hole filling of a premultiplied accumulation (rgb * w, w) on a square grid,
// in place: texels with little weight take the coarser levels' average. Texels off the
// disk never contribute.
void PushPullFill(const RmGrid& shape, Image* premultiplied_rgb, Image* weight);

}  // namespace reflpose
