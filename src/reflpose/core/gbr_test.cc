#include "reflpose/core/gbr.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

TEST(Gbr, InverseTransposeClosedForm) {
  const Gbr g{0.3, -0.7, 1.6};
  const Mat3 expected = GbrMatrix(g).inverse().transpose();
  EXPECT_LT((GbrInverseTranspose(g) - expected).norm(), 1e-14);
}

TEST(Gbr, DistortUndistortRoundTripAndFacesCamera) {
  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const Gbr g{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
    Vec3 n(nd(rng), nd(rng), -std::abs(nd(rng)) - 0.05);
    n.normalize();
    const Vec3 d = GbrDistort(n, g);
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    EXPECT_LT(d.z(), 0.0);  // lambda > 0 keeps visible normals visible
    EXPECT_LT((GbrUndistort(d, g) - n).norm(), 1e-12);
  }
}

TEST(Gbr, DistortionMatchesDepthTransform) {
  // A plane d = a u + b v has normal ~ (a, b, -1); under GBR the depth becomes
  // lambda d + mu u + nu v, whose normal must be Norm(G^-T n).
  const double a = 0.4, b = -0.2;
  const Gbr g{0.25, 0.6, 0.8};
  const Vec3 n = Vec3(a, b, -1.0).normalized();
  const Vec3 n_depth = Vec3(g.lambda * a + g.mu, g.lambda * b + g.nu, -1.0).normalized();
  EXPECT_LT((GbrDistort(n, g) - n_depth).norm(), 1e-12);
  EXPECT_NEAR(GbrDistortDepth(2.0, 1.0, 3.0, g), 0.8 * 2.0 + 0.25 + 1.8, 1e-15);
}

TEST(Gbr, CombinedTransformMapsDistortedNormals) {
  const Mat3 R21 = EulerZXZToRotation<double>(0.2, 0.6, -0.4);
  const Gbr g1{0.3, -0.1, 1.3}, g2{-0.5, 0.2, 0.7};
  const Mat3 G21 = CombinedTransform(R21, g1, g2);
  const Vec3 n2 = Vec3(0.2, -0.3, -0.9).normalized();
  const Vec3 n1 = R21 * n2;
  const Vec3 n1d = GbrDistort(n1, g1), n2d = GbrDistort(n2, g2);
  EXPECT_LT(((G21 * n2d).normalized() - n1d).norm(), 1e-12);
  EXPECT_NEAR(G21.determinant(), g2.lambda / g1.lambda, 1e-12);
  const Mat3 G12 = CombinedTransformInverse<double>(R21, g1.mu, g1.nu, g1.lambda, g2.mu,
                                                    g2.nu, g2.lambda);
  EXPECT_LT((G12 * G21 - Mat3::Identity()).norm(), 1e-12);
}

TEST(Gbr, RandomGbrIsSeededAndHasTheAugmentationSpread) {
  std::mt19937_64 a(7), b(7);
  const Gbr x = RandomGbr(a), y = RandomGbr(b);
  EXPECT_EQ(x.mu, y.mu);
  EXPECT_EQ(x.nu, y.nu);
  EXPECT_EQ(x.lambda, y.lambda);
  // mu, nu ~ sigma N(0,1), log lambda ~ log_lambda_sigma N(0,1): sample moments of 20000 draws.
  const int n = 20000;
  double s_mu = 0, s_mu2 = 0, s_nu2 = 0, s_ll = 0, s_ll2 = 0;
  for (int i = 0; i < n; ++i) {
    const Gbr g = RandomGbr(a, 0.5, 0.25);
    ASSERT_GT(g.lambda, 0.0);
    s_mu += g.mu;
    s_mu2 += g.mu * g.mu;
    s_nu2 += g.nu * g.nu;
    s_ll += std::log(g.lambda);
    s_ll2 += std::log(g.lambda) * std::log(g.lambda);
  }
  EXPECT_NEAR(s_mu / n, 0.0, 0.02);
  EXPECT_NEAR(std::sqrt(s_mu2 / n), 0.5, 0.02);
  EXPECT_NEAR(std::sqrt(s_nu2 / n), 0.5, 0.02);
  EXPECT_NEAR(s_ll / n, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(s_ll2 / n), 0.25, 0.01);
}

}  // namespace
}  // namespace reflpose
