#include "reflpose/solver/decomposition.h"

#include <Eigen/QR>
#include <cmath>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"

namespace reflpose {

std::optional<Decomposition> DecomposeG21(const Mat3& G21, double phi, double eta,
                                          double theta, double max_sq_error) {
  const Mat3 R = EulerZXZToRotation<double>(phi, eta, theta);
  const double g3 = G21(2, 0) * G21(2, 0) + G21(2, 1) * G21(2, 1);
  const double r3 = R(2, 0) * R(2, 0) + R(2, 1) * R(2, 1);
  if (!(g3 > 0.0) || !(r3 > 1e-16)) return std::nullopt;
  const double l1 = std::sqrt(r3 / g3);
  const double l2 = G21.determinant() * l1;
  if (!(l1 > 0.0) || !(l2 > 0.0) || !std::isfinite(l1) || !std::isfinite(l2)) {
    return std::nullopt;
  }
  // Unknowns x = (mu1, nu1, mu2, nu2); gamma33 on the right uses the measured value.
  const double g33 = G21(2, 2);
  Eigen::Matrix<double, 7, 4> A = Eigen::Matrix<double, 7, 4>::Zero();
  Eigen::Matrix<double, 7, 1> b;
  A(0, 0) = R(2, 0) / l1;  b(0) = R(0, 0) - G21(0, 0);  // m11
  A(1, 0) = R(2, 1) / l1;  b(1) = R(0, 1) - G21(0, 1);  // m12
  A(2, 1) = R(2, 0) / l1;  b(2) = R(1, 0) - G21(1, 0);  // m21
  A(3, 1) = R(2, 1) / l1;  b(3) = R(1, 1) - G21(1, 1);  // m22
  // m13: gamma13 = r11 mu2 + r12 nu2 + r13 l2 - mu1 gamma33
  A(4, 0) = -g33; A(4, 2) = R(0, 0); A(4, 3) = R(0, 1); b(4) = G21(0, 2) - R(0, 2) * l2;
  // m23: gamma23 = r21 mu2 + r22 nu2 + r23 l2 - nu1 gamma33
  A(5, 1) = -g33; A(5, 2) = R(1, 0); A(5, 3) = R(1, 1); b(5) = G21(1, 2) - R(1, 2) * l2;
  // m33: l1 gamma33 = r31 mu2 + r32 nu2 + r33 l2
  A(6, 2) = R(2, 0); A(6, 3) = R(2, 1); b(6) = l1 * g33 - R(2, 2) * l2;
  const Eigen::Vector4d x = A.colPivHouseholderQr().solve(b);
  if (!x.allFinite()) return std::nullopt;
  Decomposition d;
  d.R21 = R;
  d.g1 = Gbr{x(0), x(1), l1};
  d.g2 = Gbr{x(2), x(3), l2};
  d.recompose_sq_error = (CombinedTransform(R, d.g1, d.g2) - G21).squaredNorm();
  if (!(d.recompose_sq_error <= max_sq_error)) return std::nullopt;
  return d;
}

}  // namespace reflpose
