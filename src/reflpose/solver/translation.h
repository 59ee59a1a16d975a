// Relative translation from inlier pixel correspondences (paper 3.4.1, after Harris).
#pragma once

#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {

// Under orthographic projection only the component of t21 orthogonal to both viewing
// directions (z1 and R21 z2) is observable: with x1 = R21 x2 + t21, eliminating the
// unknown depth gives r23 tx - r13 ty = -mean(r23 u~ - r13 v~), u~ = r11 u2 + r12 v2 - u1,
// v~ = r21 u2 + r22 v2 - v1 (pixels relative to the principal point, divided by the scale).
struct TranslationEstimate {
  bool ok = false;
  Vec3 observable_direction = Vec3::Zero();  // unit, orthogonal to z1 and R21 z2 (camera 1)
  double observable_value = 0.0;             // t21 . observable_direction [world units]
  Vec3 t21_min_norm = Vec3::Zero();          // value * direction: tz = 0, minimum norm
  Vec3 unobservable_1 = Vec3::UnitZ();       // camera-1 viewing direction z1
  Vec3 unobservable_2 = Vec3::UnitZ();       // camera-2 viewing direction R21 z2 (in cam 1)
  double rms_residual_px = 0.0;              // spread of the per-point estimates [px]
  int num_used = 0;
};

TranslationEstimate EstimateTranslation(const std::vector<PixelNormalCorr>& corrs,
                                        const std::vector<char>& inliers, const Mat3& R21,
                                        double principal_u, double principal_v,
                                        double pixels_per_unit);

}  // namespace reflpose
