// Generalised bas-relief transforms (docs/CONVENTIONS.md, "GBR ambiguity").
// Templated on the scalar so that Ceres autodiff cost functions use the same code.
#pragma once

#include <random>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

// G = [[1,0,0],[0,1,0],[mu,nu,lambda]].
template <typename T>
Eigen::Matrix<T, 3, 3> GbrMatrix(const T& mu, const T& nu, const T& lambda) {
  Eigen::Matrix<T, 3, 3> G;
  G << T(1), T(0), T(0), T(0), T(1), T(0), mu, nu, lambda;
  return G;
}
inline Mat3 GbrMatrix(const Gbr& g) { return GbrMatrix<double>(g.mu, g.nu, g.lambda); }

// G^-T = [[1,0,-mu/l],[0,1,-nu/l],[0,0,1/l]] in closed form.
template <typename T>
Eigen::Matrix<T, 3, 3> GbrInverseTranspose(const T& mu, const T& nu, const T& lambda) {
  Eigen::Matrix<T, 3, 3> M;
  M << T(1), T(0), -mu / lambda, T(0), T(1), -nu / lambda, T(0), T(0), T(1) / lambda;
  return M;
}
inline Mat3 GbrInverseTranspose(const Gbr& g) {
  return GbrInverseTranspose<double>(g.mu, g.nu, g.lambda);
}

// A random GBR of the training augmentation and of issue 4's acceptance distortion:
// mu, nu ~ sigma N(0,1), lambda = exp(log_lambda_sigma N(0,1)).
Gbr RandomGbr(std::mt19937_64& rng, double sigma = 0.5, double log_lambda_sigma = 0.5);

// Distorted normal n' = Norm(G^-T n).
Vec3 GbrDistort(const Vec3& n, const Gbr& g);
// Undistorted normal n = Norm(G^T n').
Vec3 GbrUndistort(const Vec3& n_distorted, const Gbr& g);
// Depth under GBR: lambda d + mu u + nu v.
inline double GbrDistortDepth(double d, double u, double v, const Gbr& g) {
  return g.lambda * d + g.mu * u + g.nu * v;
}

// The GBR that brings a normal map to its canonical form, the same for every GBR of it.
// A GBR maps the slopes (a, b) = (nx / nz, ny / nz) to (lambda a - mu, lambda b - nu): one
// scale and one offset per slope, so the medians of a and b over the mask move with the
// offsets and their median absolute deviations with the scale. The returned g makes
// GbrDistort(n, g) have zero median slopes and a mean MAD of `spread` (exactly, for any GBR of
// the input and the same mask). Pixels where mask > 0.5 and nz < -1e-6 (facing the camera) count; throws
// std::invalid_argument when fewer than 16 do, or when their slopes have no spread.
Gbr CanonicalGbr(const Image& normals, const Image& mask, double spread = 0.5);
// normals (3 channels) with GbrDistort(n, g) where mask > 0.5 (zero-length normals left alone).
Image DistortNormalMap(const Image& normals, const Image& mask, const Gbr& g);

// Combined transform G21 = G1^-T R21 G2^T, so that n1' ~ G21 n2'.
template <typename T>
Eigen::Matrix<T, 3, 3> CombinedTransform(const Eigen::Matrix<T, 3, 3>& R21, const T& mu1,
                                         const T& nu1, const T& lambda1, const T& mu2,
                                         const T& nu2, const T& lambda2) {
  return GbrInverseTranspose(mu1, nu1, lambda1) * R21 *
         GbrMatrix(mu2, nu2, lambda2).transpose();
}
inline Mat3 CombinedTransform(const Mat3& R21, const Gbr& g1, const Gbr& g2) {
  return CombinedTransform<double>(R21, g1.mu, g1.nu, g1.lambda, g2.mu, g2.nu, g2.lambda);
}

// Inverse of the combined transform, G12 = G21^-1 = G2^-T R21^T G1^T, in closed form.
template <typename T>
Eigen::Matrix<T, 3, 3> CombinedTransformInverse(const Eigen::Matrix<T, 3, 3>& R21,
                                                const T& mu1, const T& nu1, const T& lambda1,
                                                const T& mu2, const T& nu2, const T& lambda2) {
  return GbrInverseTranspose(mu2, nu2, lambda2) * R21.transpose() *
         GbrMatrix(mu1, nu1, lambda1).transpose();
}

}  // namespace reflpose
