// The paper's "w/o RM" ablation: ignore the GBR ambiguity and solve R21 from pixel + 3D
// correspondences with eq. (3), N1 = R21 N2 (2-point Kabsch hypotheses in RANSAC, scored
// like g1, refined with Ceres on the inliers). Later benchmarks compare against it.
#pragma once

#include <optional>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/options.h"

namespace reflpose {

struct NoRmResult {
  bool ok = false;
  Mat3 R21 = Mat3::Identity();
  std::vector<char> inliers;
  int num_inliers = 0;
  double score = 0.0;
  double time_s = 0.0;
};

// Kabsch: the rotation R minimising sum |a_i - R b_i|^2 (nullopt when degenerate).
std::optional<Mat3> KabschRotation(const std::vector<Vec3>& a, const std::vector<Vec3>& b);

NoRmResult SolveNoRm(const Correspondences& corrs, const Step1Options& opt);

}  // namespace reflpose
