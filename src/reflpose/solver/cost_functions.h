// Residuals of the objective f (paper eq. 10-15), templated for Ceres autodiff.
//
// One parameter block of kNumParams doubles describes the whole two-view model:
//   x = [phi, theta, offset, mu1, nu1, rho1, mu2, nu2, rho2, eta]
// with lambda_k = 0.01 + exp(rho_k) > 0 by construction (REFERENCE-NOTES) and offset the
// pixel-constraint offset [px]. Step 1 holds eta constant (any eta in (0, pi) spans the
// same G21, supplement A); the joint refinement frees it.
#pragma once

#include <cmath>
#include <cstring>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/core/types.h"

namespace reflpose {

constexpr int kNumParams = 10;
enum ParamIndex { kPhi = 0, kTheta, kOffset, kMu1, kNu1, kRho1, kMu2, kNu2, kRho2, kEta };
constexpr double kLambdaFloor = 0.01;

inline double LambdaToRho(double lambda) {
  return std::log(std::max(lambda - kLambdaFloor, 1e-12));
}

template <typename T>
struct ModelMatrices {
  Eigen::Matrix<T, 3, 3> R21, G1iT, G2iT, G1T, G2T;
};

template <typename T>
ModelMatrices<T> MakeModelMatrices(const T* x) {
  using std::exp;
  ModelMatrices<T> m;
  const T l1 = T(kLambdaFloor) + exp(x[kRho1]);
  const T l2 = T(kLambdaFloor) + exp(x[kRho2]);
  m.R21 = EulerZXZToRotation<T>(x[kPhi], x[kEta], x[kTheta]);
  m.G1iT = GbrInverseTranspose<T>(x[kMu1], x[kNu1], l1);
  m.G2iT = GbrInverseTranspose<T>(x[kMu2], x[kNu2], l2);
  m.G1T = GbrMatrix<T>(x[kMu1], x[kNu1], l1).transpose();
  m.G2T = GbrMatrix<T>(x[kMu2], x[kNu2], l2).transpose();
  return m;
}

// The last value computed from a parameter block, per thread: every residual block of one
// problem evaluates the same x (Ceres seeds the same Jets for each), so what depends on x alone
// is formed once per evaluation instead of once per row. The key is compared byte for byte (a
// mismatch only recomputes), so the result is the one computed afresh.
template <typename T, typename Value>
struct ParamCache {
  bool valid = false;
  unsigned char key[sizeof(T) * kNumParams];  // the bytes of x
  Value value;
  template <typename F>
  const Value& Get(const T* x, F make) {
    const void* bytes = static_cast<const void*>(x);
    if (!valid || std::memcmp(key, bytes, sizeof(key)) != 0) {
      value = make(x);
      std::memcpy(key, bytes, sizeof(key));
      valid = true;
    }
    return value;
  }
};

template <typename T>
Eigen::Matrix<T, 3, 1> Normalized(const Eigen::Matrix<T, 3, 1>& v) {
  using std::sqrt;
  return v / sqrt(v.squaredNorm());
}

// Pixel + 3D correspondence: 7 residuals
//   [pixel_weight * p, n1' - Norm(G21 n2'), n2' - Norm(G12 n1')], all times sqrt(weight).
struct PixelNormalResidual {
  PixelNormalResidual(const PixelNormalCorr& c, double weight, double pixel_weight)
      : c_(c), sw_(std::sqrt(weight)), pw_(pixel_weight) {}

  template <typename T>
  struct Terms {  // what depends on x alone
    Eigen::Matrix<T, 3, 3> G21, G12;
    T cp, sp, ct, st;
  };

  template <typename T>
  static Terms<T> MakeTerms(const T* x) {
    using std::cos;
    using std::sin;
    const ModelMatrices<T> m = MakeModelMatrices(x);
    Terms<T> o;
    o.G21 = m.G1iT * m.R21 * m.G2T;
    o.G12 = m.G2iT * m.R21.transpose() * m.G1T;
    o.cp = cos(x[kPhi]);
    o.sp = sin(x[kPhi]);
    o.ct = cos(x[kTheta]);
    o.st = sin(x[kTheta]);
    return o;
  }

  template <typename T>
  bool operator()(const T* x, T* r) const {
    thread_local ParamCache<T, Terms<T>> cache;
    const Terms<T>& m = cache.Get(x, MakeTerms<T>);
    const T p = T(c_.uv1.x()) * m.cp + T(c_.uv1.y()) * m.sp -
                T(c_.uv2.x()) * m.ct - T(c_.uv2.y()) * m.st - x[kOffset];
    r[0] = T(sw_ * pw_) * p;
    const Eigen::Matrix<T, 3, 1> a = Normalized<T>(m.G21 * c_.n2.cast<T>());
    const Eigen::Matrix<T, 3, 1> b = Normalized<T>(m.G12 * c_.n1.cast<T>());
    for (int k = 0; k < 3; ++k) {
      r[1 + k] = T(sw_) * (T(c_.n1(k)) - a(k));
      r[4 + k] = T(sw_) * (T(c_.n2(k)) - b(k));
    }
    return true;
  }

  PixelNormalCorr c_;
  double sw_, pw_;
};

// Depth of a pixel + 3D correspondence (PixelNormalCorr::d1, d2): 3 residuals
//   depth_weight * (P1 - A P2 - t) * sqrt(weight), A = G1 R21 G2^-1 = G21^-T,
// P_k = (u_k, v_k, d_k) [px]; t (3) is a second parameter block.
struct DepthResidual {
  DepthResidual(const PixelNormalCorr& c, double weight, double depth_weight)
      : p1_(c.uv1.x(), c.uv1.y(), c.d1), p2_(c.uv2.x(), c.uv2.y(), c.d2), s_(std::sqrt(weight) * depth_weight) {}

  template <typename T>
  static Eigen::Matrix<T, 3, 3> MakeA(const T* x) {
    const ModelMatrices<T> m = MakeModelMatrices(x);
    return m.G1T.transpose() * m.R21 * m.G2iT.transpose();
  }

  template <typename T>
  bool operator()(const T* x, const T* t, T* r) const {
    thread_local ParamCache<T, Eigen::Matrix<T, 3, 3>> cache;
    const Eigen::Matrix<T, 3, 3>& A = cache.Get(x, MakeA<T>);
    const Eigen::Matrix<T, 3, 1> q = A * p2_.cast<T>();
    for (int k = 0; k < 3; ++k) r[k] = T(s_) * (T(p1_(k)) - q(k) - t[k]);
    return true;
  }

  Vec3 p1_, p2_;
  double s_;
};

// Omega: maps a distorted normal of view k to the distorted normal of view j whose mirror
// reflection points the same way: Norm(Gj^-T refl^-1(R_jk refl(Gk^T n))) (paper eq. 15).
template <typename T>
Eigen::Matrix<T, 3, 1> TransferReflection(const Eigen::Matrix<T, 3, 3>& Gk_T,
                                          const Eigen::Matrix<T, 3, 3>& R_jk,
                                          const Eigen::Matrix<T, 3, 3>& Gj_iT,
                                          const Eigen::Matrix<T, 3, 1>& n_k) {
  const Eigen::Matrix<T, 3, 1> l = R_jk * Reflect<T>(Gk_T * n_k);
  return Normalized<T>(Gj_iT * ReflectInverse<T>(l));
}

// Reflection correspondence: 6 residuals [n1' - Omega_12(n2'), n2' - Omega_21(n1')].
struct ReflectionResidual {
  ReflectionResidual(const ReflectionCorr& c, double weight)
      : c_(c), sw_(std::sqrt(weight)) {}

  template <typename T>
  bool operator()(const T* x, T* r) const {
    thread_local ParamCache<T, ModelMatrices<T>> cache;
    const ModelMatrices<T>& m = cache.Get(x, MakeModelMatrices<T>);
    const Eigen::Matrix<T, 3, 1> a =
        TransferReflection<T>(m.G2T, m.R21, m.G1iT, c_.n2.cast<T>());
    const Eigen::Matrix<T, 3, 3> R12 = m.R21.transpose();
    const Eigen::Matrix<T, 3, 1> b = TransferReflection<T>(m.G1T, R12, m.G2iT, c_.n1.cast<T>());
    for (int k = 0; k < 3; ++k) {
      r[k] = T(sw_) * (T(c_.n1(k)) - a(k));
      r[3 + k] = T(sw_) * (T(c_.n2(k)) - b(k));
    }
    return true;
  }

  ReflectionCorr c_;
  double sw_;
};

}  // namespace reflpose
