// Final joint refinement of all parameters (phi, eta, theta, G1, G2 and the pixel offset)
// on the inliers of both steps: the full objective f of paper eq. (10) with a soft-L1 loss.
// Not part of the paper's two-step algorithm; it polishes the step-2 answer with every
// consistent correspondence at once.
#pragma once

#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/options.h"

namespace reflpose {

struct JointModel {
  EulerZXZ euler;        // R21 angles [rad]
  Gbr g1, g2;            // GBR of each view
  double offset = 0.0;   // pixel-constraint offset [px]
};

// Refines *m in place. Each term is normalised by its (weighted) count as in eq. (10).
// Returns false (and leaves *m unchanged) if Ceres fails or there is nothing to fit.
bool JointRefine(const Correspondences& corrs, const std::vector<char>& pixel_inliers,
                 const std::vector<char>& reflection_inliers, double pixel_weight,
                 const JointRefineOptions& opt, JointModel* m);

}  // namespace reflpose
