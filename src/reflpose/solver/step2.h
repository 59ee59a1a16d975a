// Step 2 of the two-step solver (supplement C): sweep eta, decompose G21 analytically for
// each value (supplement B) and keep the decomposition that best explains the reflection
// correspondences (score g2 with s_reg).
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/options.h"
#include "reflpose/solver/scores.h"

namespace reflpose {

struct Step2Result {
  bool ok = false;               // eta resolved: a valid decomposition with inliers
  std::string message;           // why not, when !ok
  double eta = 0.0;              // [rad], in (-pi, pi]
  Decomposition decomposition;   // R21, G1, G2 at eta
  double score = 0.0;            // g2 (with s_reg) at eta
  std::vector<char> inliers;     // hard inliers per reflection row
  int num_inliers = 0;
  int num_evaluated = 0;         // decompositions tried
  int num_rejected = 0;          // ... rejected by the re-composition check
  std::vector<double> coarse_eta_deg;    // the coarse sweep, for plots and diagnostics
  std::vector<double> coarse_score;      // g2 per coarse eta (0 where rejected)
  double time_s = 0.0;           // wall time [s]
};

// g2 with s_reg for one eta, or a negative value when the decomposition is rejected.
double EvaluateEta(const Correspondences& corrs, const Step1Model& m, double eta,
                   const Step2Options& opt, Decomposition* dec);

Step2Result RunStep2(const Correspondences& corrs, const Step1Model& m,
                     const Step2Options& opt);

}  // namespace reflpose
