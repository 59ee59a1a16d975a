// Shape from the silhouette alone (the issue-5 baseline and the networks' starting point,
// REFERENCE-NOTES "Single-view shape": an initial convex bump): the mask is inflated to the
// height h = sqrt(d (2 D - d)) of its Euclidean distance d to the boundary (D = the largest
// d), exact for a disk (a sphere), smoothed inside the mask (normalised Gaussian, sigma = D/16,
// against medial-axis creases), and normals follow from the height's gradient.
#pragma once

#include "reflpose/core/image.h"

namespace reflpose {

struct SilhouetteShape {
  Image height;   // H x W x 1 height toward the camera [px], 0 outside the mask
  Image normals;  // H x W x 3 unit camera-frame normals (n_z < 0), 0 outside the mask
};

// smoothing: Gaussian sigma as a fraction of D (0 = none). Throws std::invalid_argument on
// an empty mask, one with more than one channel, or a negative smoothing.
constexpr double kSilhouetteSmoothing = 1.0 / 16.0;
SilhouetteShape InflateSilhouette(const Image& mask, double smoothing = kSilhouetteSmoothing);

}  // namespace reflpose
