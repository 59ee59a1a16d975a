// Random numbers, sample warps and piecewise-constant distributions (pbrt-v4 style).
// Everything random in render/ takes an explicit seed and draws from Rng.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "reflpose/core/rotation.h"
#include "reflpose/core/types.h"

namespace reflpose {

// PCG32 (O'Neill): small, fast, seedable; stream selects an independent sequence.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0, uint64_t stream = 0) { Seed(seed, stream); }
  void Seed(uint64_t seed, uint64_t stream = 0) {
    state_ = 0u;
    inc_ = (stream << 1u) | 1u;
    NextU32();
    state_ += seed + 0x853c49e6748fea9bULL;
    NextU32();
  }
  uint32_t NextU32() {
    const uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    const uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
    const uint32_t rot = uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31));
  }
  // Uniform in [0, 1).
  double Uniform() { return std::min(NextU32() * 0x1p-32, 0x1.fffffffffffffp-1); }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  int UniformInt(int n) { return int(Uniform() * n); }  // [0, n)
  double Normal() {  // Box-Muller, standard normal
    const double u1 = std::max(Uniform(), 1e-300), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
  }
  Vec3 UnitVector() {
    const double z = Uniform(-1.0, 1.0), p = 2.0 * kPi * Uniform();
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    return Vec3(r * std::cos(p), r * std::sin(p), z);
  }
  Mat3 Rotation() {  // uniform on SO(3): a random unit quaternion (w, x, y, z drawn in that order)
    Eigen::Quaterniond q(Normal(), Normal(), Normal(), Normal());
    q.normalize();
    return q.toRotationMatrix();
  }

 private:
  uint64_t state_ = 0, inc_ = 1;
};

// Mixes integers into one seed (for deriving per-item seeds reproducibly).
inline uint64_t MixSeed(uint64_t a, uint64_t b) {
  uint64_t z = a * 0x9e3779b97f4a7c15ULL + b + 0x632be59bd9b4e019ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Radical inverse base 2 (van der Corput) for Hammersley point sets.
inline double RadicalInverse2(uint32_t i) {
  i = (i << 16u) | (i >> 16u);
  i = ((i & 0x55555555u) << 1u) | ((i & 0xAAAAAAAAu) >> 1u);
  i = ((i & 0x33333333u) << 2u) | ((i & 0xCCCCCCCCu) >> 2u);
  i = ((i & 0x0F0F0F0Fu) << 4u) | ((i & 0xF0F0F0F0u) >> 4u);
  i = ((i & 0x00FF00FFu) << 8u) | ((i & 0xFF00FF00u) >> 8u);
  return i * 0x1p-32;
}

// Orthonormal frame with z = n (Duff et al. 2017, branchless).
struct Frame {
  Vec3 x, y, z;
  explicit Frame(const Vec3& n) : z(n) {
    const double s = std::copysign(1.0, n.z());
    const double a = -1.0 / (s + n.z()), b = n.x() * n.y() * a;
    x = Vec3(1.0 + s * n.x() * n.x() * a, s * b, -s * n.x());
    y = Vec3(b, s + n.y() * n.y() * a, -n.y());
  }
  Vec3 ToLocal(const Vec3& v) const { return Vec3(v.dot(x), v.dot(y), v.dot(z)); }
  Vec3 FromLocal(const Vec3& v) const { return v.x() * x + v.y() * y + v.z() * z; }
};

// Cosine-weighted hemisphere around +z; pdf = cos(theta) / pi.
inline Vec3 SampleCosineHemisphere(double u1, double u2) {
  const double r = std::sqrt(u1), p = 2.0 * kPi * u2;
  return Vec3(r * std::cos(p), r * std::sin(p), std::sqrt(std::max(0.0, 1.0 - u1)));
}

// Piecewise-constant 1D distribution over [0, 1) with n cells.
class Distribution1D {
 public:
  Distribution1D() = default;
  explicit Distribution1D(const std::vector<double>& f);
  int size() const { return int(func_.size()); }
  double integral() const { return integral_; }  // of the (non-normalised) function over [0,1)
  // Continuous sample in [0,1); pdf w.r.t. [0,1); offset = chosen cell.
  double Sample(double u, double* pdf, int* offset) const;
  double Pdf(int cell) const { return integral_ > 0 ? func_[cell] / integral_ : 1.0; }

 private:
  std::vector<double> func_, cdf_;
  // Guide table (cutpoint method): guide_[k] = last i with cdf_[i] <= k / n, so that
  // Sample searches only [guide_[k], guide_[k+1]] instead of the whole CDF.
  std::vector<int> guide_;
  double integral_ = 0.0;
};

// Piecewise-constant 2D distribution on [0,1)^2: rows (v) marginal, then u conditional.
class Distribution2D {
 public:
  Distribution2D() = default;
  // f has nv rows of nu values (row-major).
  Distribution2D(const std::vector<double>& f, int nu, int nv);
  // Returns (u, v) in [0,1)^2 with pdf w.r.t. the unit square.
  Vec2 Sample(double u0, double u1, double* pdf) const;
  double Pdf(double u, double v) const;

 private:
  std::vector<Distribution1D> conditional_;
  Distribution1D marginal_;
  int nu_ = 0, nv_ = 0;
};

}  // namespace reflpose
