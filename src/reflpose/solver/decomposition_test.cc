#include "reflpose/solver/decomposition.h"

#include <gtest/gtest.h>

#include <Eigen/QR>
#include <cmath>
#include <random>
#include <vector>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/combined_transform.h"

namespace reflpose {
namespace {

struct Case {
  Mat3 R;
  EulerZXZ e;
  Gbr g1, g2;
  Mat3 G21;
};

Case RandomCase(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-kPi, kPi), ue(DegToRad(10), DegToRad(80));
  std::normal_distribution<double> nd(0, 1);
  Case c;
  c.e = EulerZXZ{u(rng), ue(rng), u(rng)};
  c.R = EulerZXZToRotation(c.e);
  c.g1 = Gbr{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
  c.g2 = Gbr{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
  c.G21 = CombinedTransform(c.R, c.g1, c.g2);
  return c;
}

TEST(Decomposition, RoundTripAtTrueEta) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 1000; ++i) {
    const Case c = RandomCase(rng);
    const auto d = DecomposeG21(c.G21, c.e.phi, c.e.eta, c.e.theta);
    ASSERT_TRUE(d);
    EXPECT_LT(RotationErrorDeg(d->R21, c.R), 1e-9);
    EXPECT_NEAR(d->g1.mu, c.g1.mu, 1e-8);
    EXPECT_NEAR(d->g1.nu, c.g1.nu, 1e-8);
    EXPECT_NEAR(d->g1.lambda, c.g1.lambda, 1e-8);
    EXPECT_NEAR(d->g2.mu, c.g2.mu, 1e-8);
    EXPECT_NEAR(d->g2.nu, c.g2.nu, 1e-8);
    EXPECT_NEAR(d->g2.lambda, c.g2.lambda, 1e-8);
    EXPECT_LT(d->recompose_sq_error, 1e-18);
  }
}

TEST(Decomposition, EverySameSignEtaDecomposesWrongSignIsRejected) {
  // The ambiguity of supplement A: any eta of the right sign explains G21 exactly.
  std::mt19937_64 rng(12);
  for (int i = 0; i < 200; ++i) {
    const Case c = RandomCase(rng);
    for (double eta_deg : {5.0, 30.0, 90.0, 150.0}) {
      const auto d = DecomposeG21(c.G21, c.e.phi, DegToRad(eta_deg), c.e.theta);
      ASSERT_TRUE(d) << eta_deg;
      EXPECT_LT((CombinedTransform(d->R21, d->g1, d->g2) - c.G21).norm(), 1e-9);
      EXPECT_GT(d->g1.lambda, 0.0);
      EXPECT_GT(d->g2.lambda, 0.0);
      EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, DegToRad(-eta_deg), c.e.theta)) << eta_deg;
    }
  }
}

TEST(Decomposition, DegenerateEtaAndBadInputRejected) {
  std::mt19937_64 rng(13);
  const Case c = RandomCase(rng);
  EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, 0.0, c.e.theta));
  EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, kPi, c.e.theta));
  EXPECT_FALSE(DecomposeG21(-c.G21, c.e.phi, c.e.eta, c.e.theta));  // det < 0
}


// The parameter volume that maps onto one combined transform: |det d(G21 / |G21|, eta) /
// d(phi, eta, theta, mu1, nu1, lambda1, mu2, nu2, lambda2)| by central differences, G21 in
// coordinates of the tangent space of the unit sphere of 3 x 3 matrices (scale is not observed).
double LogFamilyJacobian(const EulerZXZ& e, const Gbr& g1, const Gbr& g2) {
  using V9 = Eigen::Matrix<double, 9, 1>;
  auto unit = [](const V9& p) {
    Mat3 M = CombinedTransform(EulerZXZToRotation(EulerZXZ{p(0), p(1), p(2)}), Gbr{p(3), p(4), p(5)},
                               Gbr{p(6), p(7), p(8)});
    if (M.determinant() < 0) M = -M;
    M /= M.norm();
    return V9(Eigen::Map<const V9>(M.data()));
  };
  V9 p;
  p << e.phi, e.eta, e.theta, g1.mu, g1.nu, g1.lambda, g2.mu, g2.nu, g2.lambda;
  const V9 f0 = unit(p);
  // An orthonormal basis of the tangent space at f0: the last 8 columns of a QR of [f0, I].
  Eigen::Matrix<double, 9, 10> A;
  A << f0, Eigen::Matrix<double, 9, 9>::Identity();
  const Eigen::Matrix<double, 9, 9> Q = Eigen::HouseholderQR<Eigen::Matrix<double, 9, 10>>(A).householderQ();
  const Eigen::Matrix<double, 8, 9> P = Q.rightCols<8>().transpose();
  Eigen::Matrix<double, 9, 9> J = Eigen::Matrix<double, 9, 9>::Zero();
  const double h = 1e-6;
  for (int k = 0; k < 9; ++k) {
    V9 a = p, b = p;
    a(k) += h;
    b(k) -= h;
    J.block<8, 1>(0, k) = P * (unit(a) - unit(b)) / (2 * h);
  }
  J(8, 1) = 1.0;
  return std::log(std::abs(J.determinant()));
}

TEST(Decomposition, FamilyVolumeGrowsAsSinSquaredEta) {
  // Along one family (G21 fixed, eta free) the parameter volume per unit of G21, 1 / |J|, is
  // proportional to sin^2(eta): the factor RmAlignOptions::family_measure gives the GBR priors.
  std::mt19937_64 rng(14);
  for (int i = 0; i < 20; ++i) {
    const Case c = RandomCase(rng);
    std::vector<double> v;
    for (double eta_deg : {8.0, 20.0, 45.0, 70.0, 120.0}) {
      const auto d = DecomposeG21(c.G21, c.e.phi, DegToRad(eta_deg), c.e.theta);
      ASSERT_TRUE(d) << eta_deg;
      const double s = std::sin(DegToRad(eta_deg));
      v.push_back(-LogFamilyJacobian(EulerZXZ{c.e.phi, DegToRad(eta_deg), c.e.theta}, d->g1, d->g2) - 2.0 * std::log(s));
    }
    for (double x : v) EXPECT_NEAR(x, v[0], 1e-4) << i;
    // and not as any other power of sin(eta): the volume itself does change along the family
    const auto a = DecomposeG21(c.G21, c.e.phi, DegToRad(8.0), c.e.theta);
    const auto b = DecomposeG21(c.G21, c.e.phi, DegToRad(70.0), c.e.theta);
    EXPECT_GT(LogFamilyJacobian(EulerZXZ{c.e.phi, DegToRad(8.0), c.e.theta}, a->g1, a->g2) -
                  LogFamilyJacobian(EulerZXZ{c.e.phi, DegToRad(70.0), c.e.theta}, b->g1, b->g2),
              3.5);  // 2 log(sin 70 deg / sin 8 deg) = 3.82
  }
}

}  // namespace
}  // namespace reflpose
