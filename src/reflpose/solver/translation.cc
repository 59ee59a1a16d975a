#include "reflpose/solver/translation.h"

#include <cmath>

namespace reflpose {

TranslationEstimate EstimateTranslation(const std::vector<PixelNormalCorr>& corrs,
                                        const std::vector<char>& inliers, const Mat3& R21,
                                        double principal_u, double principal_v,
                                        double pixels_per_unit) {
  TranslationEstimate t;
  t.unobservable_2 = R21.col(2);
  const Vec2 a(R21(1, 2), -R21(0, 2));  // coefficients of (tx, ty)
  const double na = a.norm();
  if (!(na > 1e-9)) return t;  // parallel viewing directions: nothing observable this way
  double sum = 0.0, sum2 = 0.0;
  int n = 0;
  for (size_t i = 0; i < corrs.size(); ++i) {
    if (!inliers.empty() && !inliers[i]) continue;
    const double u1 = corrs[i].uv1.x() - principal_u, v1 = corrs[i].uv1.y() - principal_v;
    const double u2 = corrs[i].uv2.x() - principal_u, v2 = corrs[i].uv2.y() - principal_v;
    const double ut = R21(0, 0) * u2 + R21(0, 1) * v2 - u1;
    const double vt = R21(1, 0) * u2 + R21(1, 1) * v2 - v1;
    const double rhs = -(R21(1, 2) * ut - R21(0, 2) * vt) / na;  // [px] along a/|a|
    sum += rhs;
    sum2 += rhs * rhs;
    ++n;
  }
  if (n == 0) return t;
  const double mean = sum / n;
  t.rms_residual_px = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
  t.observable_direction = Vec3(a.x() / na, a.y() / na, 0.0);
  t.observable_value = mean / pixels_per_unit;
  t.t21_min_norm = t.observable_value * t.observable_direction;
  t.num_used = n;
  t.ok = true;
  return t;
}

}  // namespace reflpose
