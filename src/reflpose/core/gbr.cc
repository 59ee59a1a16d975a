#include "reflpose/core/gbr.h"

#include <cmath>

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

}  // namespace reflpose
