#include "reflpose/core/gbr.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace reflpose {

Gbr RandomGbr(std::mt19937_64& rng, double sigma, double log_lambda_sigma) {
  std::normal_distribution<double> nd(0.0, 1.0);
  Gbr g;
  g.mu = sigma * nd(rng);
  g.nu = sigma * nd(rng);
  g.lambda = std::exp(log_lambda_sigma * nd(rng));
  return g;
}

Vec3 GbrDistort(const Vec3& n, const Gbr& g) {
  return (GbrInverseTranspose(g) * n).normalized();
}

Vec3 GbrUndistort(const Vec3& n_distorted, const Gbr& g) {
  return (GbrMatrix(g).transpose() * n_distorted).normalized();
}

namespace {
double Median(std::vector<double> v) {
  const size_t k = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}
}  // namespace

Gbr CanonicalGbr(const Image& normals, const Image& mask, double spread) {
  if (normals.channels != 3 || mask.width != normals.width || mask.height != normals.height)
    throw std::invalid_argument("CanonicalGbr: needs a 3-channel normal map and a mask of its size");
  std::vector<double> a, b;
  for (int y = 0; y < normals.height; ++y)
    for (int x = 0; x < normals.width; ++x) {
      if (mask.at(x, y, 0) <= 0.5f) continue;
      const double nz = normals.at(x, y, 2);
      if (!(nz < -1e-6)) continue;
      a.push_back(normals.at(x, y, 0) / nz);
      b.push_back(normals.at(x, y, 1) / nz);
    }
  if (a.size() < 16) throw std::invalid_argument("fewer than 16 masked normals face the camera (n_z < 0, docs/CONVENTIONS.md)");
  const double ma = Median(a), mb = Median(b);
  for (double& v : a) v = std::abs(v - ma);
  for (double& v : b) v = std::abs(v - mb);
  const double s = 0.5 * (Median(a) + Median(b));
  if (!(s > 1e-9)) throw std::invalid_argument("the masked normals have no spread of slopes (a plane)");
  // a' = lambda a - mu with lambda = spread / s and mu = lambda ma.
  Gbr g;
  g.lambda = spread / s;
  g.mu = g.lambda * ma;
  g.nu = g.lambda * mb;
  return g;
}

Image DistortNormalMap(const Image& normals, const Image& mask, const Gbr& g) {
  Image out = normals;
  const Mat3 M = GbrInverseTranspose(g);
  for (int y = 0; y < normals.height; ++y)
    for (int x = 0; x < normals.width; ++x) {
      if (mask.at(x, y, 0) <= 0.5f) continue;
      const Vec3 n(normals.at(x, y, 0), normals.at(x, y, 1), normals.at(x, y, 2));
      const Vec3 m = M * n;
      const double len = m.norm();
      if (!(len > 0.0)) continue;
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(m[c] / len);
    }
  return out;
}

}  // namespace reflpose
