// The two-step relative-pose solver end to end (paper 3.4, supplements B and C):
// step 1 (G21, phi, theta) -> step 2 (eta, R21, G1, G2) -> joint refinement -> t21.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/joint_refine.h"
#include "reflpose/solver/options.h"
#include "reflpose/solver/step1.h"
#include "reflpose/solver/step2.h"
#include "reflpose/solver/translation.h"

namespace reflpose {

struct SolverReport {
  bool step1_ok = false;       // G21, phi, theta estimated
  bool eta_resolved = false;   // R21, G1, G2 estimated (needs reflection correspondences)
  std::string message;         // what went wrong or what is missing; empty on full success
  Step1Result step1;           // G21, phi, theta, inliers, scores
  Step2Result step2;           // eta sweep result (R21 before the joint refinement)
  bool joint_refined = false;  // the joint refinement ran and was kept
  Mat3 R21 = Mat3::Identity(); // final cam1_from_cam2 (valid when eta_resolved)
  EulerZXZ euler;              // final angles [rad]
  Gbr g1, g2;                  // final GBRs
  std::vector<char> pixel_normal_inliers;  // final hard inliers (g1 thresholds)
  std::vector<char> reflection_inliers;    // final hard inliers (g2 threshold)
  TranslationEstimate translation;         // observable part of t21 (when eta_resolved)
  double time_joint_s = 0.0;   // [s]
  double time_total_s = 0.0;   // [s]
};

// Returns an empty string when the correspondences are usable, else a one-line reason
// (non-finite values, zero-length normals, weights of the wrong length or negative).
std::string ValidateCorrespondences(const Correspondences& corrs);

// Never throws on data problems: failures are reported in the report's flags and message.
// Throws std::invalid_argument only for invalid options.
SolverReport SolveRelativePose(const Correspondences& corrs, const SolverOptions& opt);

// Step 2, joint refinement and translation after a step 1 already run on the same
// pixel + 3D rows with the same options (e.g. by the RM alignment): the same report as
// SolveRelativePose without repeating the RANSAC. time_total_s covers this call only.
SolverReport SolveFromStep1(const Correspondences& corrs, const Step1Result& step1, const SolverOptions& opt);

// The step-1 model of a relative rotation taken as the combined transform (G1 = G2 = I):
// G21 = R21 normalised, (phi, theta) read off it, the pixel offset averaged over the
// inlier rows (all rows when inliers is empty).
Step1Model Step1ModelFromRotation(const Mat3& R21, const Correspondences& corrs, const std::vector<char>& inliers);

// Step 2, joint refinement and translation from a rotation estimated otherwise instead of
// step 1's RANSAC (paper supplement E, where an SfM rotation stands in for G21): the seed's
// pixel + 3D inliers are scored like step 1's, then eta is resolved by the reflection rows.
SolverReport SolveSeededByRotation(const Correspondences& corrs, const Mat3& R21_seed, const std::vector<char>& seed_inliers,
                                   const SolverOptions& opt);

}  // namespace reflpose
