// Options of the two-step solver. Plain structs: a default and a unit on every field,
// Check() for validation (DESIGN.md, "Style").
#pragma once

#include <string>

#include "reflpose/solver/ransac.h"

namespace reflpose {

struct Step1Options {
  RansacOptions ransac;                // hypotheses, early stopping and the seed
  int sample_size = 4;                 // pixel + 3D correspondences per sample (paper: M1 = 4)
  double pixel_threshold_px = 5.0;     // T_I of g1 [px]
  double normal_threshold_deg = 20.0;  // T_N of g1 [deg]
  double pixel_weight = 0.1;           // pixel residual scale in f1 [1/px] (REFERENCE: /10)
  double loss_scale = 0.1;             // soft-L1 scale of the robust refit [residual units]
  int refine_rounds = 2;               // refit on inliers, rescore, repeat
  int refine_max_iterations = 50;      // Ceres iterations per refit
  double gauge_eta_deg = 45.0;         // eta held fixed while fitting G21 [deg], in (0, 180)
  int min_inliers = 4;                 // fewer hard inliers = failure
  // Depth (rows with PixelNormalCorr::d1, d2): the point transform P1' = G21^-T P2' + t adds
  // hypotheses (4-row fits, solver/point_transform.h), a factor exp(-|e|^2/T_D^2) to g1 and a
  // residual depth_weight * e [1/px] to the refit. depth_threshold_px = 0 ignores depth.
  double depth_threshold_px = 4.0;     // T_D [px]
  double depth_weight = 0.3;           // [1/px]
  // Threads scoring the hypotheses (ransac.threads is set from it); the result does not depend
  // on it. The refit stays on one thread: Ceres's per-thread partial sums would make its result
  // vary in the last bits from run to run.
  int threads = 1;
  std::string Check() const;           // empty when valid, else what is wrong
};

struct Step2Options {
  double reflection_threshold_deg = 10.0;  // T_R of g2 [deg]
  double coarse_step_deg = 1.0;            // eta grid over [0, 360) [deg]
  int num_candidates = 3;                  // coarse local maxima refined further
  double fine_step_deg = 0.01;             // finest local grid step (levels of /10) [deg]
  double polish_half_width_deg = 0.05;     // final golden-section bracket [deg]
  double polish_tolerance_deg = 1e-7;      // final golden-section tolerance [deg]
  double sreg_exponent = 0.1;              // g2 = s_reg^e * mean(...) (REFERENCE-NOTES)
  double max_recompose_sq_error = 1e-3;    // decomposition check ||.||_F^2
  int min_inliers = 1;                     // fewer hard inliers = eta not resolved
  double max_abs_mu_nu = 3.0;              // plausible GBRs (GbrBounds): decompositions beyond
  double max_abs_log_lambda = 2.0;         // these are not candidates
  std::string Check() const;
};

struct JointRefineOptions {
  bool enabled = true;             // refine all 9 parameters on both inlier sets at the end
  double loss_scale = 0.1;         // soft-L1 scale [residual units]
  int max_iterations = 100;        // Ceres iterations
  double reflection_weight = 1.0;  // weight of the reflection term relative to the 3D term
  std::string Check() const;
};

struct SolverOptions {
  Step1Options step1;
  Step2Options step2;
  JointRefineOptions joint;
  double principal_u = 0.0;      // c_u shared by both views, for translation [px]
  double principal_v = 0.0;      // c_v shared by both views [px]
  double pixels_per_unit = 1.0;  // orthographic scale s [px per world unit]
  std::string Check() const;
};

}  // namespace reflpose
