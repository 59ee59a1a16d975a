// Shape from the silhouette alone (the issue-5 baseline and the networks' starting point,
// REFERENCE-NOTES "Single-view shape": an initial convex bump): the mask is inflated to the
// height h = sqrt(d (2 D - d)) of its Euclidean distance d to the boundary (D = the largest
// d), exact for a disk (a sphere), smoothed inside the mask (normalised Gaussian, sigma = D/16,
// against medial-axis creases), and normals follow from the height's gradient.
#pragma once

#include <vector>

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

// The mask's extent along in-plane directions: entry k is the width [px] of the object pixels
// (mask > 0.5, each a unit square) projected on (cos a, sin a), a = k x 180 / bins deg. Under
// orthographic projection the extent of an object along the relative rotation's axis is the same
// in both views (the pixel constraint of CONVENTIONS.md holds for the two frontier points), so
// view 1's width at phi equals view 2's at theta (docs/matching.md, "Silhouette widths").
// Throws std::invalid_argument on an empty or multi-channel mask or bins < 1.
std::vector<double> MaskWidths(const Image& mask, int bins = 720);
// The width at any angle [rad] (period pi), linear between the entries of MaskWidths.
double WidthAt(const std::vector<double>& widths, double angle);
// |W1(phi) - W2(theta)| / mean(W1(phi), W2(theta)): how far a relative rotation with z-x-z angles
// (phi, eta, theta) is from the two silhouettes' width constraint (0 = satisfied; the same for
// both Euler branches). 0 when either table is empty.
double WidthMismatch(const std::vector<double>& widths1, const std::vector<double>& widths2, double phi, double theta);

}  // namespace reflpose
