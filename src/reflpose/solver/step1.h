// Step 1 of the two-step solver (paper 3.4, supplement C): RANSAC over pixel + 3D
// correspondences for the combined transform G21 and the Euler angles (phi, theta),
// scored by g1, then a robust (soft-L1) refit of f1 on the inliers.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/cost_functions.h"
#include "reflpose/solver/options.h"
#include "reflpose/solver/scores.h"

namespace ceres {
class Problem;
}

namespace reflpose {

struct Step1Result {
  bool ok = false;             // a model with >= min_inliers inliers was found
  std::string message;         // why not, when !ok
  Step1Model model;            // G21 (normalised), phi, theta, offset
  double score = 0.0;          // g1 of the final model
  double ransac_score = 0.0;   // g1 of the best RANSAC hypothesis, before the refit
  std::vector<char> inliers;   // hard inliers of the final model (per pixel_normal row)
  int num_inliers = 0;
  int iterations = 0;          // RANSAC samples drawn
  int num_models = 0;          // hypotheses scored
  double time_s = 0.0;         // wall time of step 1 [s]
};

// Minimal solver for one sample: (phi, theta) from the sample's pixels, then G21 by DLT,
// both plain and constrained by (phi, theta); with use_depth and depth on every sample row, also
// G21 = A^-T of the sample's point transform (solver/point_transform.h). Appends 0-3 normalised
// models.
void EstimateStep1Models(const Correspondences& corrs, const std::vector<int>& sample,
                         std::vector<Step1Model>* models, bool use_depth = false);

// Parameter vector (cost_functions.h) of a step-1 model, decomposed at the gauge eta.
// Returns false when the model cannot be decomposed there (det <= 0).
bool Step1ModelToParams(const Step1Model& m, double gauge_eta, double* x);
// Step-1 model from a parameter vector (re-normalised).
bool ParamsToStep1Model(const double* x, Step1Model* m);

// Adds residual blocks on (x, t) to a refit's problem: x the kNumParams model parameters
// (cost_functions.h), t the point transform's offset (3; initialised from the rows' depths).
using Step1ExtraTerms = std::function<void(ceres::Problem* problem, double* x, double* t)>;

// Robust refit of f1 over the masked correspondences, from the model in *m; extra (optional)
// adds further residual blocks to the same problem (solver/dense_step1.h); *t_out (optional)
// receives the refit's point-transform offset t (its start when nothing constrained it).
bool RefineStep1(const Correspondences& corrs, const std::vector<char>& mask,
                 const Step1Options& opt, Step1Model* m, const Step1ExtraTerms& extra = {},
                 Vec3* t_out = nullptr);

Step1Result RunStep1(const Correspondences& corrs, const Step1Options& opt);

}  // namespace reflpose
