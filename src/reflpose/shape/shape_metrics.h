// Single-view accuracy metrics (issue 5 acceptance): mean angular normal error, raw and
// after the best-fitting GBR, and the RM error where observed.
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {

// The GBR g that best explains predicted normals as a distortion of the truth,
// pred ~ Norm(G^-T gt), i.e. min over (mu, nu, lambda) of sum_P |Norm(G^T pred) - gt|^2
// (linear cross-product initialisation, then damped Gauss-Newton). lambda stays >= 0.05.
// Throws std::invalid_argument on size mismatch or an empty mask.
Gbr FitGbr(const Image& pred, const Image& gt, const Image& mask);

// Mean angle [deg] between pred (undistorted by g first when g is given: Norm(G^T pred))
// and gt over the mask's pixels where both are non-zero.
double MeanAngularErrorDeg(const Image& pred, const Image& gt, const Image& mask, const Gbr* undistort = nullptr);

// Relative L1 error of an RM against a reference over the reference's observed texels
// (confidence >= min_confidence, on the disk): sum |pred - ref| / sum |ref| over RGB.
// Both grids must share layout and size. Returns -1 when no texel is observed.
double RmRelativeError(const RmGrid& pred, const RmGrid& ref, float min_confidence = 0.05f);

}  // namespace reflpose
