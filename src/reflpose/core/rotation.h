// Rotations and z-x-z Euler angles (docs/CONVENTIONS.md, "Frames and cameras").
#pragma once

#include <cmath>

#include "reflpose/core/types.h"

namespace reflpose {

constexpr double kPi = 3.14159265358979323846;
inline double DegToRad(double deg) { return deg * kPi / 180.0; }
inline double RadToDeg(double rad) { return rad * 180.0 / kPi; }

// Wraps an angle to (-pi, pi].
double WrapAngle(double a);

template <typename T>
Eigen::Matrix<T, 3, 3> RotZ(const T& a) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<T, 3, 3> R;
  R << cos(a), -sin(a), T(0), sin(a), cos(a), T(0), T(0), T(0), T(1);
  return R;
}

template <typename T>
Eigen::Matrix<T, 3, 3> RotX(const T& a) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<T, 3, 3> R;
  R << T(1), T(0), T(0), T(0), cos(a), -sin(a), T(0), sin(a), cos(a);
  return R;
}

// R21 = Rz(phi) Rx(eta) Rz(-theta).
template <typename T>
Eigen::Matrix<T, 3, 3> EulerZXZToRotation(const T& phi, const T& eta, const T& theta) {
  return RotZ(phi) * RotX(eta) * RotZ(T(-theta));
}
inline Mat3 EulerZXZToRotation(const EulerZXZ& e) {
  return EulerZXZToRotation<double>(e.phi, e.eta, e.theta);
}

// Inverse of EulerZXZToRotation. Returns eta in [0, pi] unless negative_eta is set, then
// the equivalent (phi + pi, -eta, theta + pi) with eta in [-pi, 0]. Near eta = 0 or pi
// (|sin eta| < 1e-9) only phi - theta (resp. phi + theta) is defined: theta is set to 0.
EulerZXZ RotationToEulerZXZ(const Mat3& R, bool negative_eta = false);

// Geodesic angle between two rotations, arccos((trace(A B^T) - 1) / 2), in degrees.
double RotationErrorDeg(const Mat3& A, const Mat3& B);

// True if R is orthonormal with det +1 within tol (max abs entry error of R R^T - I).
bool IsRotation(const Mat3& R, double tol = 1e-6);

// Rotation from an axis-angle vector (angle = norm, radians).
Mat3 RotationFromAxisAngle(const Vec3& w);

// Projects a near-rotation onto SO(3) (SVD).
Mat3 ProjectToRotation(const Mat3& M);

}  // namespace reflpose
