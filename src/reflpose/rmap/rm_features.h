// Network input of the RM feature extractor (REFERENCE-NOTES "Correspondence features"):
// 10 channels per texel of an S x S reflectance map, zero off the disk:
//   0-2  log(1 + E / c), c = the median luminance of the observed texels (exposure-free),
//   3-5  the same map at half angular resolution (2x2 box down, bilinear up),
//   6-8  the texel's direction (reflection layout: the reflected ray l; normal layout: n),
//   9    its solid angle relative to the disk centre's (reflection layout: sin(pi r)/(pi r)).
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {

constexpr int kRmFeatureChannels = 10;

// Median luminance (Rec. 709 weights) of the on-disk texels with confidence >= min_confidence;
// -1 when there is none. The robust scale c of the RM input and of the RM alignment.
double RmMedianLuminance(const RmGrid& rm, float min_confidence);

// `valid` (optional) gets S x S x 1: 1 where the texel is on the disk and its confidence is
// at least min_confidence (the texels matched), else 0. Throws std::invalid_argument on an
// empty grid.
Image RmFeatureInput(const RmGrid& rm, float min_confidence, Image* valid);

}  // namespace reflpose
