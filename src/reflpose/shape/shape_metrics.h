// Single-view accuracy metrics (issue 5 acceptance): mean angular normal error, raw and
// after the best-fitting GBR, and the RM error where observed.
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {

// Range of the fitted GBR. The defaults are the solver's plausibility bounds (solver's
// GbrBounds: |mu|, |nu| <= 3, |log lambda| <= 2), i.e. the distortions the pipeline can undo.
// Without bounds the fit can run off to mu, nu, lambda -> infinity, where Norm(G^T pred)
// tends to one constant normal: a degenerate "best fit" that scores a constant normal map,
// whatever the prediction (it did on views of thin, oblique meshes).
struct GbrFitBounds {
  double max_abs_mu_nu = 3.0;
  double max_abs_log_lambda = 2.0;
};

// The GBR g that best explains predicted normals as a distortion of the truth,
// pred ~ Norm(G^-T gt), i.e. min over (mu, nu, lambda) within the bounds of
// sum_P |Norm(G^T pred) - gt|^2 (linear cross-product initialisation clamped to the bounds,
// then damped Gauss-Newton projected onto them).
// Throws std::invalid_argument on size mismatch or an empty mask.
Gbr FitGbr(const Image& pred, const Image& gt, const Image& mask, const GbrFitBounds& bounds = {});

// Mean angle [deg] between pred (undistorted by g first when g is given: Norm(G^T pred))
// and gt over the mask's pixels where both are non-zero.
double MeanAngularErrorDeg(const Image& pred, const Image& gt, const Image& mask, const Gbr* undistort = nullptr);

// Relative L1 error of an RM against a reference over the reference's observed texels
// (confidence >= min_confidence, on the disk): sum |pred - ref| / sum |ref| over RGB.
// Both grids must share layout and size. Returns -1 when no texel is observed.
double RmRelativeError(const RmGrid& pred, const RmGrid& ref, float min_confidence = 0.05f);

}  // namespace reflpose
