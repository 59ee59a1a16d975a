#include "reflpose/core/rotation.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>

namespace reflpose {

double WrapAngle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

EulerZXZ RotationToEulerZXZ(const Mat3& R, bool negative_eta) {
  EulerZXZ e;
  // atan2 of the column/row norm is accurate near eta = 0 and pi, unlike acos(r33).
  const double s = std::hypot(R(0, 2), R(1, 2));
  e.eta = std::atan2(s, R(2, 2));
  if (s > 1e-9) {
    e.phi = std::atan2(R(0, 2), -R(1, 2));
    e.theta = std::atan2(-R(2, 0), R(2, 1));
  } else if (R(2, 2) > 0.0) {
    // R = Rz(phi - theta): only the difference is defined.
    e.theta = 0.0;
    e.phi = std::atan2(R(1, 0), R(0, 0));
  } else {
    // R = Rz(phi) diag(1,-1,-1) Rz(-theta): only the sum is defined.
    e.theta = 0.0;
    e.phi = std::atan2(R(1, 0), R(0, 0));
  }
  if (negative_eta) {
    e.phi = WrapAngle(e.phi + kPi);
    e.theta = WrapAngle(e.theta + kPi);
    e.eta = -e.eta;
  }
  return e;
}

double RotationErrorDeg(const Mat3& A, const Mat3& B) {
  // acos loses precision near 0; use the rotation vector of A B^T instead.
  const Mat3 D = A * B.transpose();
  const double c = std::clamp((D.trace() - 1.0) / 2.0, -1.0, 1.0);
  const Vec3 v(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1));
  const double s = 0.5 * v.norm();
  return RadToDeg(std::atan2(s, c));
}

bool IsRotation(const Mat3& R, double tol) {
  if (!R.allFinite()) return false;
  const double orth = (R * R.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff();
  return orth <= tol && std::abs(R.determinant() - 1.0) <= 3.0 * tol;
}

Mat3 RotationFromAxisAngle(const Vec3& w) {
  const double a = w.norm();
  if (a < 1e-15) return Mat3::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

Mat3 ProjectToRotation(const Mat3& M) {
  Eigen::JacobiSVD<Mat3> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

}  // namespace reflpose
