// Mirror reflection of the view ray and its inverse (docs/CONVENTIONS.md).
#pragma once

#include <cmath>

#include "reflpose/core/types.h"

namespace reflpose {

// omega_o = (0, 0, -1): from a surface point toward the (orthographic) camera.
inline Vec3 OmegaO() { return Vec3(0.0, 0.0, -1.0); }

// refl(n) = -omega_o + 2 (omega_o . n) n / (n . n). n need not be unit.
template <typename T>
Eigen::Matrix<T, 3, 1> Reflect(const Eigen::Matrix<T, 3, 1>& n) {
  const Eigen::Matrix<T, 3, 1> w(T(0), T(0), T(-1));
  return -w + (T(2) * w.dot(n) / n.dot(n)) * n;
}

// refl^-1(l) = Norm(l + omega_o): the half vector between l and omega_o.
template <typename T>
Eigen::Matrix<T, 3, 1> ReflectInverse(const Eigen::Matrix<T, 3, 1>& l) {
  const Eigen::Matrix<T, 3, 1> h = l + Eigen::Matrix<T, 3, 1>(T(0), T(0), T(-1));
  return h / h.norm();
}

// Angle between two vectors in radians, accurate at 0 and pi.
inline double AngleBetween(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace reflpose
