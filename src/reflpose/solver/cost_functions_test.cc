// Jacobians of the autodiff residuals against central finite differences.
#include "reflpose/solver/cost_functions.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include "reflpose/solver/synthetic.h"

namespace reflpose {
namespace {

template <typename Functor, int kRes>
void CheckJacobian(const Functor* f, const double* x0) {
  ceres::AutoDiffCostFunction<Functor, kRes, kNumParams> cost(new Functor(*f));
  double r[kRes], J[kRes * kNumParams];
  const double* params[] = {x0};
  double* jac[] = {J};
  ASSERT_TRUE(cost.Evaluate(params, r, jac));
  for (int p = 0; p < kNumParams; ++p) {
    double xp[kNumParams], xm[kNumParams];
    std::copy(x0, x0 + kNumParams, xp);
    std::copy(x0, x0 + kNumParams, xm);
    const double h = 1e-6;
    xp[p] += h;
    xm[p] -= h;
    double rp[kRes], rm[kRes];
    (*f)(xp, rp);
    (*f)(xm, rm);
    for (int k = 0; k < kRes; ++k) {
      const double fd = (rp[k] - rm[k]) / (2 * h);
      EXPECT_NEAR(J[k * kNumParams + p], fd, 1e-6 * std::max(1.0, std::abs(fd)))
          << "residual " << k << " param " << p;
    }
  }
}

TEST(CostFunctions, JacobiansMatchFiniteDifferences) {
  SyntheticOptions o;
  o.num_pixel_normal = 3;
  o.num_reflection = 3;
  const SyntheticSet s = GenerateSynthetic(o, 5);
  // A point away from the truth so that residuals are non-zero.
  const double x[kNumParams] = {s.euler.phi + 0.1, s.euler.theta - 0.05, 3.0,
                                s.g1.mu + 0.1, s.g1.nu - 0.1, LambdaToRho(s.g1.lambda) + 0.2,
                                s.g2.mu - 0.2, s.g2.nu + 0.1, LambdaToRho(s.g2.lambda) - 0.1,
                                s.euler.eta + 0.05};
  for (const auto& c : s.corrs.pixel_normal) {
    const PixelNormalResidual f(c, 0.7, 0.1);
    CheckJacobian<PixelNormalResidual, 7>(&f, x);
  }
  for (const auto& c : s.corrs.reflection) {
    const ReflectionResidual f(c, 0.3);
    CheckJacobian<ReflectionResidual, 6>(&f, x);
  }
}

TEST(CostFunctions, ResidualsVanishAtTruth) {
  SyntheticOptions o;
  o.num_pixel_normal = 20;
  o.num_reflection = 20;
  const SyntheticSet s = GenerateSynthetic(o, 6);
  const Vec2 c(s.principal_u, s.principal_v);
  // The true offset: the pixel constraint is exact for the principal-point-centred
  // coordinates up to the translation term; estimate it from the first row.
  const PixelNormalCorr& c0 = s.corrs.pixel_normal[0];
  const double off = c0.uv1.x() * std::cos(s.euler.phi) + c0.uv1.y() * std::sin(s.euler.phi) -
                     c0.uv2.x() * std::cos(s.euler.theta) - c0.uv2.y() * std::sin(s.euler.theta);
  const double x[kNumParams] = {s.euler.phi, s.euler.theta, off, s.g1.mu, s.g1.nu,
                                LambdaToRho(s.g1.lambda), s.g2.mu, s.g2.nu,
                                LambdaToRho(s.g2.lambda), s.euler.eta};
  for (const auto& pc : s.corrs.pixel_normal) {
    double r[7];
    PixelNormalResidual(pc, 1.0, 0.1)(x, r);
    for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9);
  }
  for (const auto& rc : s.corrs.reflection) {
    double r[6];
    ReflectionResidual(rc, 1.0)(x, r);
    for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9);
  }
}

}  // namespace
}  // namespace reflpose
